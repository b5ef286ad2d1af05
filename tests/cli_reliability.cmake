# Reliability of the CLI (label cli): writes to stdout and to files are
# checked, outputs cannot overwrite each other, long keys and values give
# short messages fast, non-finite numbers never reach a file, derived
# quantities name the inputs that made them, limits are refused up front,
# signals stop a run cleanly and a killed run leaves complete rows.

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
run 3 "$L" simulate "$D/wire.toml" --set initial.stretch=1e10 --set integrator.solver=ceres --set integrator.max_subdivisions=1 --out "$D/out"
stderr_is_error "solver failure: step [0-9]+ did not converge"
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
  liebeam_cli_test(non_finite_outputs [=[
# Magnitudes that overflow double: exit 3 naming the quantity and the key,
# and no file holds inf or nan (energy.csv had inf, with exit 0).
no_inf() {
  if grep -Eqil '(^|,)-?(inf|nan)' "$1"/*.csv; then fail "inf/nan in $(grep -Eil '(^|,)-?(inf|nan)' "$1"/*.csv)"; fi
}
"$L" example pinned-pendulum > "$D/p.toml" || fail "example"
run 3 "$L" simulate "$D/p.toml" --set beam.length=1e300 --out "$D/a" --quiet
stderr_is_error "non-finite result: the .* is inf at t = .*overflow.*inputs of extreme magnitude: beam.length = 1e\+300"
no_inf "$D/a"
grep -q '"status": "failed"' "$D/a/summary.json" || fail "summary.json not failed"
"$L" example steel-wire > "$D/w.toml" || fail "example"
run 3 "$L" simulate "$D/w.toml" --set initial.stretch=1e300 --out "$D/b" --quiet
stderr_is_error "non-finite result: the potential energy is inf at t = 0 s .*initial.stretch = 1e\+300"
no_inf "$D/b"
[ "$(cat "$D/b/energy.csv")" = "$HEADER" ] || fail "energy.csv is not its header alone after a non-finite start"
# modes: a linearisation that overflows is a named failure (exit 3), not an
# internal error of the eigen-solver.
"$L" example flying-beam > "$D/f.toml" || fail "example"
run 3 "$L" modes "$D/f.toml" --set beam.stiffness.EI2=1e308 --out "$D/c" --quiet
stderr_is_error "the linearised stiffness matrix is not finite .*overflow.*inputs of extreme magnitude: beam.stiffness.EI2 = 1e\+308"
]=])

  liebeam_cli_test(derived_messages [=[
# A derived quantity that vanishes or overflows names the input behind it.
"$L" example guitar-string > "$D/g.toml" || fail "example"
run 2 "$L" simulate "$D/g.toml" --set string.tension=1e-300 --out "$D/a" --quiet
stderr_is_error "inputs of extreme magnitude: string.tension = 1e-300"
run 2 "$L" synth "$D/g.toml" --set string.length=1e-300 --out "$D/a" --quiet
stderr_is_error "inputs of extreme magnitude: string.length = 1e-300"
"$L" example cantilever > "$D/r.toml" || fail "example"
grep -q '^\[beam.section\]' "$D/r.toml" || fail "cantilever has no [beam.section]"
run 2 "$L" static "$D/r.toml" --set beam.section.radius=1e-300 --out "$D/a" --quiet
stderr_is_error "GJ = 0 .*inputs of extreme magnitude: beam.section.radius = 1e-300"
]=])

  liebeam_cli_test(size_limits [=[
# Sizes refused before any memory is taken, naming the key or the limit.
flying_beam
run 2 "$L" simulate "$FB" --set beam.elements=10000000 --out "$D/a"
stderr_is_error "beam.elements = 10000000 .*100000"
run 2 "$L" static --set beam.elements=5000 --out "$D/a"
stderr_is_error "N = 5000 elements exceed the 1000 of a static equilibrium"
run 2 "$L" modes --set string.elements=5000 --out "$D/a"
stderr_is_error "N = 5000 elements exceed the 1000 of (a static equilibrium|the linearised modes)"
]=])

  liebeam_cli_test(unwritable_output [=[
# A folder that exists but takes no files is exit 2 in every subcommand,
# before any work.
[ -d /proc ] || { echo "no /proc: skipped"; exit 0; }
for cmd in simulate static modes synth; do
  run 2 "$L" $cmd --out /proc --quiet
  stderr_is_error "cannot write in output directory '/proc'"
done
]=])

  liebeam_cli_test(write_failure [=[
# The first failed write stops the run: exit 1 naming the file and the
# reason, the run short of its planned steps, no temporary file left.
flying_beam
mkdir -p "$D/out"
ln -s /dev/full "$D/out/trajectory.csv"
run 1 "$L" simulate "$FB" --set integrator.duration=100 --set beam.elements=40 --out "$D/out" --quiet
stderr_is_error "error writing .*trajectory.csv: No space left on device; the run stopped at step [0-9]+$"
steps=$(sed -n 's/.*the run stopped at step \([0-9]*\)$/\1/p' "$D/stderr")
[ "$steps" -lt 100000 ] || fail "ran to the end ($steps steps) after a failed write"
grep -q '"status": "failed"' "$D/out/summary.json" || fail "summary.json not failed"
grep -q 'No space left on device' "$D/out/summary.json" || fail "summary.json does not say why"
ls "$D/out" | grep -q 'tmp' && fail "temporary file left: $(ls "$D/out")"
true
]=])

  liebeam_cli_test(stale_outputs [=[
# A second run into the same folder: its VTK series replaces the first's,
# and what it does not write is listed in summary.json.
"$L" simulate --set audio.duration=0.002 --set output.vtk=true --set output.every=4 --out "$D/o" --quiet || fail "first run"
[ -f "$D/o/sound.wav" ] || fail "no sound.wav"
n1=$(ls "$D/o/vtk" | wc -l)
flying_beam
run 0 "$L" simulate "$FB" --set integrator.duration=0.0004 --set output.vtk=true --out "$D/o" --quiet
n2=$(ls "$D/o/vtk" | wc -l)
[ "$n2" -lt "$n1" ] && [ "$n2" -eq "$(grep -c '<DataSet' "$D/o/trajectory.pvd")" ] || fail "vtk: $n1 then $n2 frames, pvd lists $(grep -c '<DataSet' "$D/o/trajectory.pvd")"
tr -d ' \n' < "$D/o/summary.json" | grep -q '"stale_files":\["sound.wav"\]' || fail "stale_files: $(grep -A2 stale "$D/o/summary.json")"
]=])

  liebeam_cli_test(signals [=[
# SIGTERM and SIGINT stop a run cleanly: exit 143 / 130, summary.json
# "interrupted", complete rows, a playable WAV of the sound so far.
stop_with() {
  local sig=$1 want=$2 dir="$D/$1"
  "$L" simulate --set audio.duration=30 --out "$dir" --quiet 2> "$D/stderr" &
  local pid=$!
  local n=0
  while [ ! -s "$dir/energy.csv" ] || [ "$(wc -l < "$dir/energy.csv")" -lt 3 ]; do
    sleep 0.2; n=$((n + 1)); [ $n -lt 300 ] || { kill -9 $pid; fail "$sig: no rows after 60 s"; }
  done
  kill -$sig $pid
  wait $pid
  local rc=$?
  [ "$rc" -eq "$want" ] || { cat "$D/stderr" >&2; fail "$sig: exit $rc, expected $want"; }
  stderr_is_error "interrupted by SIG$sig at step [0-9]+ .*valid up to it"
  grep -q '"status": "interrupted"' "$dir/summary.json" || fail "$sig: summary.json not interrupted"
  local rows; rows=$(($(wc -l < "$dir/energy.csv") - 1))
  csv_ok "$dir/energy.csv" 12 "$rows"
  [ -s "$dir/sound.wav" ] || fail "$sig: no sound.wav"
}
stop_with TERM 143
stop_with INT 130
]=])

  liebeam_cli_test(killed_run "WAVCHECK='${_cli_dir}/liebeam_wav_check'\n" [=[
# kill -9: the rows flushed about once a second are complete lines, and the
# sound so far is a playable WAV (its header brought up to date each time).
"$L" simulate --set audio.duration=30 --out "$D/o" --quiet 2> /dev/null &
pid=$!
n=0
while [ ! -s "$D/o/energy.csv" ] || [ "$(wc -l < "$D/o/energy.csv")" -lt 3 ]; do
  sleep 0.2; n=$((n + 1)); [ $n -lt 300 ] || { kill -9 $pid; fail "no rows after 60 s"; }
done
sleep 1.3
kill -9 $pid
wait $pid 2> /dev/null
for f in energy.csv trajectory.csv; do
  [ "$(tail -c 1 "$D/o/$f" | od -An -c | tr -d ' ')" = '\n' ] || fail "$f: last line cut"
done
rows=$(($(wc -l < "$D/o/energy.csv") - 1))
csv_ok "$D/o/energy.csv" 12 "$rows"
"$WAVCHECK" "$D/o/sound.wav" > "$D/wav" || fail "sound.wav unreadable after kill -9"
read -r rate channels frames peak < "$D/wav"
[ "$rate" -eq 44100 ] && [ "$frames" -gt 0 ] || fail "sound.wav after kill -9: $(cat "$D/wav")"
]=])
  liebeam_cli_test(resume_bitwise [=[
# A run killed with -9 at a random moment after a checkpoint and resumed
# ends with the files of an uninterrupted run, byte for byte (summary.json:
# all but its times), for every scheme; the strike's hammer and the sound too.
flying_beam
"$L" example flying-spaghetti > "$D/fs.toml" || fail "example"
case_() {  # NAME CONFIG ARGS...
  local n=$1 c=$2; shift 2
  "$L" simulate $c "$@" --out "$D/$n-u" --quiet || fail "$n: uninterrupted run"
  "$L" simulate $c "$@" --out "$D/$n-k" --quiet 2> /dev/null &
  local pid=$! waited=0
  while [ ! -f "$D/$n-k/checkpoint.bin" ]; do
    sleep 0.02; waited=$((waited + 1)); [ $waited -lt 3000 ] || { kill -9 $pid; fail "$n: no checkpoint"; }
  done
  local delay="0.$((RANDOM % 10))"
  sleep "$delay"
  kill -9 $pid 2> /dev/null
  wait $pid 2> /dev/null
  grep -q '"status": "running"' "$D/$n-k/summary.json" || fail "$n: the run ended before kill -9 (after ${delay} s): lengthen it"
  "$L" simulate --resume "$D/$n-k" --quiet || fail "$n: resume (killed ${delay} s after the first checkpoint)"
  for f in energy.csv trajectory.csv $( [ -f "$D/$n-u/sound.wav" ] && echo sound.wav ); do
    cmp "$D/$n-u/$f" "$D/$n-k/$f" || fail "$n: $f differs after resume (killed ${delay} s after the first checkpoint)"
  done
  diff <(grep -Ev 'seconds|real_time_factor' "$D/$n-u/summary.json") \
       <(grep -Ev 'seconds|real_time_factor' "$D/$n-k/summary.json") >&2 || fail "$n: summary.json differs"
  echo "$n: bitwise after kill -9 ${delay} s after the first checkpoint"
}
# Runs of 2–3 s (a tenth under the sanitizers, which are 10× slower).
f=1 strike=0.4; [ "$SANITIZED" = 1 ] && f=10 strike=0.04
case_ explicit "$FB" --set integrator.duration=$((400 / f)) --set output.every=10 --set output.checkpoint_every=$((4000 / f))
case_ implicit "$D/fs.toml" --set integrator.scheme=implicit --set integrator.duration=$((150 / f)) --set output.every=10 --set output.checkpoint_every=$((5000 / f))
case_ energy-momentum "$D/fs.toml" --set integrator.scheme=energy-momentum --set integrator.duration=$((120 / f)) --set output.every=10 --set output.checkpoint_every=$((5000 / f))
case_ strike "" --set audio.duration=$strike --set output.checkpoint_every=$((2000 / f))
# Refused: a folder without a checkpoint, and --resume with a config.
run 2 "$L" simulate --resume "$D"
stderr_is_error "no checkpoint.bin there"
run 2 "$L" simulate "$FB" --resume "$D/explicit-k"
stderr_is_error "--resume DIR takes the config"
# A cut checkpoint is refused, not half-read.
head -c 100 "$D/explicit-k/checkpoint.bin" > "$D/cut.bin" && mv "$D/cut.bin" "$D/explicit-k/checkpoint.bin"
run 2 "$L" simulate --resume "$D/explicit-k"
stderr_is_error "checkpoint.bin: checkpoint: truncated"
]=])
endif()
