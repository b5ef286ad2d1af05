# Reliability of the CLI (label cli; issue-13 defects): writes to stdout are
# checked, outputs cannot overwrite each other, long keys and values give
# short messages fast.

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  liebeam_cli_test(stdout_full [=[
# A full stdout (a full disk, /dev/full) is exit 1 naming it, not a silent 0.
full() {
  "$@" > /dev/full 2> "$D/stderr"
  local rc=$?
  [ "$rc" -eq 1 ] || fail "exit $rc, expected 1: $*"
  stderr_is_error "cannot write to stdout: No space left on device"
}
flying_beam
full "$L" example piano-c4
full "$L" example --list
full "$L" keys
full "$L" modes --json --quiet --out "$D/modes"
full "$L" static --json --quiet --out "$D/static"
full "$L" simulate "$FB" --json --quiet --set integrator.duration=0.002 --out "$D/sim"
full "$L" synth --json --quiet --set audio.duration=0.01 --set string.elements=25 --out "$D/synth"
]=])

  liebeam_cli_test(output_collisions [=[
# The sound cannot replace another output of the same run.
run 2 "$L" simulate --set audio.file=summary.json --out "$D/a"
stderr_is_error 'audio.file = "summary.json" is the run.s summary.json'
run 2 "$L" simulate --set audio.file=energy.csv --out "$D/a"
stderr_is_error 'audio.file = "energy.csv" is the run.s energy.csv'
run 2 "$L" synth --set audio.file=synth.json --out "$D/a"
stderr_is_error 'audio.file = "synth.json" is the run.s synth.json'
[ ! -e "$D/a/summary.json" ] || fail "a file was written for a refused config"
]=])

  liebeam_cli_test(no_foreign_logging [=[
# The Ceres reference solver failing: one line of liebeam's, no glog lines
# ("Logging before InitGoogleLogging()", "Terminating: …") before it.
"$L" example steel-wire > "$D/wire.toml" || fail "example steel-wire"
run 3 "$L" simulate "$D/wire.toml" --set initial.stretch=1e300 --set integrator.solver=ceres --set integrator.max_subdivisions=1 --out "$D/out"
stderr_is_error "solver failure: step 0 did not converge"
]=])

  liebeam_cli_test(long_input_messages [=[
# A 100 kB unknown key: the did-you-mean search skips keys of unlike length
# (it took 21 s), and the message keeps its start and end (≤ 700 bytes).
python3 -c "print('[' + 'a' * 100000 + ']')" > "$D/long_key.toml"
start=$(date +%s)
run 2 timeout 10 "$L" simulate "$D/long_key.toml"
[ $(( $(date +%s) - start )) -le 5 ] || fail "the error took more than 5 s"
stderr_is_error "long_key\.toml:1:2: unknown key 'aaa.*bytes….*aaa'$"
[ "$(wc -c < "$D/stderr")" -le 700 ] || fail "message of $(wc -c < "$D/stderr") bytes"
# A 10 MB string value is quoted by its start and end only.
flying_beam
python3 - "$FB" "$D/long_value.toml" <<'PY'
import sys
text = open(sys.argv[1]).read()
assert 'scheme = "explicit"' in text
open(sys.argv[2], "w").write(text.replace('scheme = "explicit"', 'scheme = "' + "x" * 10000000 + '"', 1))
PY
run 2 "$L" simulate "$D/long_value.toml"
stderr_is_error 'integrator\.scheme = "xxx.*bytes….*must be one of "explicit", "implicit", "energy-momentum"'
[ "$(wc -c < "$D/stderr")" -le 700 ] || fail "message of $(wc -c < "$D/stderr") bytes"
]=])
endif()
