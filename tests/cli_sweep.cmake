# CLI tests of `liebeam sweep` (label cli), with the helpers of cli.cmake.
# The table must not depend on how many cases run at once; a failing case is
# recorded with its reason; a second run resumes; bad sweep files are exit 2.

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  liebeam_cli_test(sweep [=[
cat > "$D/study.toml" <<'EOF'
[sweep]
base = "flying-beam"
[[sweep.parameter]]
key = "integrator.dt"
values = [1.0e-3, 5.0e-4, 0.02]   # 0.02 s is above the explicit stable step: that case fails
[[sweep.parameter]]
key = "integrator.scheme"
values = ["explicit", "energy-momentum"]
[[sweep.parameter]]
key = "integrator.duration"
values = [0.1]
EOF
# The table without its time columns (wall_seconds, cpu_seconds: 15, 16)
# and with the output folder's name taken out of the reasons.
strip_times() { sed -e 's/"[^"]*"//g' -e "s#$D/[a-z]*/base.toml#BASE#" "$1" | cut -d, -f1-14,17; }
run 3 "$L" sweep "$D/study.toml" --jobs 1 --out "$D/one" --quiet
run 3 "$L" sweep "$D/study.toml" --jobs 2 --out "$D/two" --quiet
[ "$(wc -l < "$D/one/sweep.csv")" -eq 7 ] || fail "sweep.csv: $(cat "$D/one/sweep.csv")"
head -1 "$D/one/sweep.csv" | grep -q '^case,integrator.dt,integrator.scheme,integrator.duration,status,exit_code,reason,steps,energy_max_rel_error' \
  || fail "sweep.csv header: $(head -1 "$D/one/sweep.csv")"
[ "$(strip_times "$D/one/sweep.csv")" = "$(strip_times "$D/two/sweep.csv")" ] || fail "--jobs 1 and --jobs 2 differ"
# Grid order (last parameter fastest), the failure recorded with its reason.
grep -q '^4,0.02,explicit,0.1,bad-input,2,.*exceeds the explicit scheme.s stable estimate' "$D/one/sweep.csv" \
  || fail "case 4: $(sed -n 6p "$D/one/sweep.csv")"
grep -q '^1,0.001,energy-momentum,0.1,ok,0,,100,' "$D/one/sweep.csv" || fail "case 1: $(sed -n 3p "$D/one/sweep.csv")"
# Each case is an ordinary run with its own folder.
summary "$D/one/case-001/summary.json" ok
# The energy–momentum cases conserve energy (to 1e-11), the explicit ones do not exactly.
awk -F, 'NR > 1 && $3 == "energy-momentum" && !($9 < 1e-11) { exit 1 }' "$D/one/sweep.csv" || fail "energy-momentum energy error"
awk -F, 'NR > 1 && $3 == "explicit" && $5 == "ok" && !($9 > 1e-8) { exit 1 }' "$D/one/sweep.csv" || fail "explicit energy error"
"$CMAKE" -E cat "$D/one/sweep.json" | grep -q '"combine": "grid"' || fail "sweep.json"
# Resume: a second run reuses every finished case (same table), and a case
# whose folder lost its case.json runs again.
rm "$D/one/case-002/case.json"
run 3 "$L" sweep "$D/study.toml" --jobs 2 --out "$D/one"
grep -q "6 cases .*1 to run, 5 resumed" "$D/stderr" || fail "resume: $(cat "$D/stderr")"
[ "$(strip_times "$D/one/sweep.csv")" = "$(strip_times "$D/two/sweep.csv")" ] || fail "resumed table differs"
# zip: lists of one length, element by element.
cat > "$D/zip.toml" <<'EOF'
[sweep]
base = "flying-beam"
combine = "zip"
[[sweep.parameter]]
key = "integrator.dt"
values = [1.0e-3, 5.0e-4]
[[sweep.parameter]]
key = "integrator.duration"
values = [0.01, 0.02]
EOF
run 0 "$L" sweep "$D/zip.toml" --out "$D/zip" --quiet
grep -q '^1,5e-04,0.02,ok,0,,40,' "$D/zip/sweep.csv" || fail "zip: $(cat "$D/zip/sweep.csv")"
# Bad sweep files: exit 2, one line naming the culprit.
printf '[sweep]\nbase = "flying-beam"\n[[sweep.parameter]]\nkey = "integrator.dtt"\nvalues = [1]\n' > "$D/bad_key.toml"
run 2 "$L" sweep "$D/bad_key.toml" --out "$D/bad"
stderr_is_error 'sweep.parameter\[0\].key = "integrator.dtt" is not a config key'
printf '[sweep]\nbase = "no-such"\n[[sweep.parameter]]\nkey = "integrator.dt"\nvalues = [1]\n' > "$D/bad_base.toml"
run 2 "$L" sweep "$D/bad_base.toml" --out "$D/bad"
stderr_is_error 'sweep.base = "no-such": neither an example'
printf '[sweep]\nbase = "flying-beam"\ncombine = "zip"\nfoo = 1\n' > "$D/bad_table.toml"
run 2 "$L" sweep "$D/bad_table.toml" --out "$D/bad"
stderr_is_error 'sweep.foo: unknown key'
printf '[sweep]\nbase = "flying-beam"\ncombine = "zip"\n[[sweep.parameter]]\nkey = "integrator.dt"\nvalues = [1, 2]\n[[sweep.parameter]]\nkey = "beam.elements"\nvalues = [4]\n' > "$D/bad_zip.toml"
run 2 "$L" sweep "$D/bad_zip.toml" --out "$D/bad"
stderr_is_error 'combine = "zip" needs lists of one length'
]=])

  # examples/sweeps/piano-octave.toml: 12 struck strings with L ∝ 1/f. Run on
  # a 5 ms base (every case writes its WAV), and as `modes`: the fundamentals
  # stand in equal temperament, f1_k/f1_0 = 2^(k/12), within the stiffness
  # shift of the shorter strings (measured 5e-4).
  liebeam_cli_test(sweep_piano_octave "OCTAVE='${PROJECT_SOURCE_DIR}/examples/sweeps/piano-octave.toml'\n" [=[
"$L" example piano-c4 | sed 's/^duration = 1.0 /duration = 0.005 /' > "$D/short.toml"
grep -q '^duration = 0.005 ' "$D/short.toml" || fail "piano-c4's audio.duration line changed"
sed 's|base = "piano-c4"|base = "short.toml"|' "$OCTAVE" > "$D/octave.toml"
run 0 "$L" sweep "$D/octave.toml" --out "$D/octave" --quiet
[ "$(grep -c ',ok,0,' "$D/octave/sweep.csv")" -eq 12 ] || fail "octave: $(cat "$D/octave/sweep.csv")"
[ -s "$D/octave/case-009/A4.wav" ] || fail "case-009/A4.wav missing"
sed -e 's|base = "piano-c4"|base = "short.toml"|' -e 's|command = "simulate"|command = "modes"|' "$OCTAVE" > "$D/modes.toml"
run 0 "$L" sweep "$D/modes.toml" --out "$D/modes" --quiet
python3 - "$D/modes" <<'PY' || fail "octave fundamentals"
import json, sys
f = [json.load(open(f"{sys.argv[1]}/case-{k:03d}/modes.json"))["frequencies_hz"][0] for k in range(12)]
worst = max(abs(f[k] / f[0] / 2 ** (k / 12) - 1) for k in range(12))
print("octave: f1", [round(x, 2) for x in f], "worst ratio error", worst)
sys.exit(0 if worst < 1e-3 and abs(f[0] / 262.24 - 1) < 2e-3 else 1)
PY
]=])

  # Under mpirun (when liebeam was built with MPI): rank 0 hands the cases
  # to the other ranks and gathers the same table. Root needs
  # --allow-run-as-root; three ranks on a 2-core machine, --oversubscribe.
  if(LIEBEAM_MPIEXEC)
    liebeam_cli_test(sweep_mpi "MPIEXEC='${LIEBEAM_MPIEXEC}'\n" [=[
printf '[sweep]\nbase = "flying-beam"\n[[sweep.parameter]]\nkey = "integrator.dt"\nvalues = [1.0e-3, 5.0e-4, 0.02]\n[[sweep.parameter]]\nkey = "integrator.scheme"\nvalues = ["explicit", "energy-momentum"]\n[[sweep.parameter]]\nkey = "integrator.duration"\nvalues = [0.1]\n' > "$D/study.toml"
strip_times() { sed -e 's/"[^"]*"//g' -e "s#$D/[a-z0-9]*/base.toml#BASE#" "$1" | cut -d, -f1-14,17; }
run 3 "$L" sweep "$D/study.toml" --jobs 1 --out "$D/local" --quiet
root=""; [ "$(id -u)" -eq 0 ] && root="--allow-run-as-root"
# Sanitized: OpenMPI's libraries leak at exit (not liebeam's to fix).
[ "$SANITIZED" = 1 ] && export ASAN_OPTIONS="${ASAN_OPTIONS:-}:detect_leaks=0"
# mpirun exits with the code of the rank that failed (3: a case failed).
run 3 "$MPIEXEC" $root --oversubscribe -n 2 "$L" sweep "$D/study.toml" --out "$D/mpi"
grep -q "on 2 MPI ranks (1 workers)" "$D/stderr" || fail "not run on MPI ranks: $(head -3 "$D/stderr")"
[ "$(strip_times "$D/local/sweep.csv")" = "$(strip_times "$D/mpi/sweep.csv")" ] || fail "mpirun -n 2 and --jobs 1 differ"
run 3 "$MPIEXEC" $root --oversubscribe -n 3 "$L" sweep "$D/study.toml" --out "$D/mpi3" --quiet
[ "$(strip_times "$D/local/sweep.csv")" = "$(strip_times "$D/mpi3/sweep.csv")" ] || fail "mpirun -n 3 and --jobs 1 differ"
]=])
  endif()
endif()
