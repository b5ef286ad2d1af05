# CLI tests of `liebeam synth` (label cli), with the helpers of cli.cmake
# (included before this file: the test folder's *.cmake are included sorted).
# synth.json is checked with CMake's JSON reader (cli_check_synth.cmake).

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  file(WRITE ${_cli_dir}/cli_check_synth.cmake [=[
# cmake -DFILE=synth.json -DSAMPLES=n -DCHANNELS=c -DSTRIKE=ON|OFF -P cli_check_synth.cmake:
# the fields, the sample and channel counts, a positive peak and scale with
# peak × scale = 10^(-1/20) when normalised, and the contact report of a strike.
file(READ "${FILE}" json)
foreach(key sample_rate oversampling duration samples channels quantity unit pickups file format
            peak scale normalize excitation losses modes order internal_steps setup_seconds
            wall_seconds real_time_factor contact)
  string(JSON value ERROR_VARIABLE err GET "${json}" ${key})
  if(err)
    message(FATAL_ERROR "${FILE}: missing or invalid '${key}': ${err}")
  endif()
endforeach()
string(JSON samples GET "${json}" samples)
string(JSON channels GET "${json}" channels)
string(JSON npick LENGTH "${json}" pickups)
string(JSON quantity GET "${json}" quantity)
if(quantity STREQUAL "bridge-force" OR quantity STREQUAL "axial-bridge-force")  # one channel whatever the pickups
  set(npick 1)
endif()
if(NOT samples EQUAL SAMPLES OR NOT channels EQUAL CHANNELS OR NOT npick EQUAL CHANNELS)
  message(FATAL_ERROR "${FILE}: samples ${samples}, channels ${channels}, pickups ${npick}; expected ${SAMPLES}, ${CHANNELS}")
endif()
foreach(key count available lowest_hz highest_hz max_frequency_error elements map)
  string(JSON value ERROR_VARIABLE err GET "${json}" modes ${key})
  if(err)
    message(FATAL_ERROR "${FILE}: missing modes.${key}: ${err}")
  endif()
endforeach()
string(JSON count GET "${json}" modes count)
if(count LESS 1)
  message(FATAL_ERROR "${FILE}: modes.count = ${count}")
endif()
string(JSON peak GET "${json}" peak)
string(JSON scale GET "${json}" scale)
string(JSON rtf GET "${json}" real_time_factor)
string(JSON normalize GET "${json}" normalize)
if(NOT peak GREATER 0 OR NOT scale GREATER 0 OR NOT rtf GREATER 0)
  message(FATAL_ERROR "${FILE}: peak ${peak}, scale ${scale}, real_time_factor ${rtf}")
endif()
if(normalize)
  # peak × scale = 0.891250938 (−1 dBFS): compare in integer micro-units.
  execute_process(COMMAND awk "BEGIN { d = ${peak} * ${scale} - 0.8912509381337456; exit !(d < 1e-12 && d > -1e-12) }"
                  RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${FILE}: peak × scale ≠ 10^(-1/20): ${peak} × ${scale}")
  endif()
endif()
string(JSON ctype TYPE "${json}" contact)
if(STRIKE)
  if(NOT ctype STREQUAL "OBJECT")
    message(FATAL_ERROR "${FILE}: contact is ${ctype}, expected an object for a strike")
  endif()
  foreach(key ended duration max_force max_compression impulse release_velocity contacts)
    string(JSON value ERROR_VARIABLE err GET "${json}" contact ${key})
    if(err)
      message(FATAL_ERROR "${FILE}: missing contact.${key}: ${err}")
    endif()
  endforeach()
  string(JSON d GET "${json}" contact duration)
  if(NOT d GREATER 0)
    message(FATAL_ERROR "${FILE}: contact.duration = ${d}")
  endif()
elseif(NOT ctype STREQUAL "NULL")
  message(FATAL_ERROR "${FILE}: contact is ${ctype}, expected null")
endif()
]=])

  liebeam_cli_test(synth [=[
CS="${CHECK%/*}/cli_check_synth.cmake"
wav_ok() {  # wav_ok FILE: a RIFF/WAVE file of more than a header
  [ -s "$1" ] || fail "$1 missing or empty"
  [ "$(head -c 4 "$1")" = "RIFF" ] || fail "$1 is not RIFF"
  [ "$(head -c 12 "$1" | tail -c 4)" = "WAVE" ] || fail "$1 is not WAVE"
  [ "$(wc -c < "$1")" -gt 1000 ] || fail "$1 is too small"
}
# Built-in default (the piano-c4 example): strike, 1 s at 44.1 kHz, one channel.
run 0 "$L" synth --out "$D/def"
wav_ok "$D/def/sound.wav"
"$CMAKE" -DFILE="$D/def/synth.json" -DSAMPLES=44100 -DCHANNELS=1 -DSTRIKE=ON -P "$CS" || fail "synth.json check"
grep -Eq '^liebeam: [0-9]+ modes \(262\.[0-9]+ to .* Hz, [0-9]+ below Nyquist\), strike, 44100 samples x 1 channel' "$D/stderr" \
  || fail "end report: $(cat "$D/stderr")"
grep -q '^liebeam: note: with 200 elements the highest partials' "$D/stderr" || fail "no discretisation note: $(cat "$D/stderr")"
# The example as printed; two pickups, pcm24, a pluck; --json equal to the file; --quiet silent.
run 0 "$L" example piano-c4
cp "$D/stdout" "$D/c4.toml"
grep -q 'liebeam synth' "$D/c4.toml" || fail "piano-c4 example does not say how to run synth"
run 0 "$L" synth "$D/c4.toml" --json --quiet --out "$D/pluck" --set audio.duration=0.1 \
  --set 'audio.pickups=[0.3, 0.7]' --set audio.format=pcm24 --set audio.modes=20 \
  --set 'excitation={type="pluck", position=0.2, amplitude=0.002}' --set audio.quantity=displacement
cmp -s "$D/stdout" "$D/pluck/synth.json" || fail "--json output differs from synth.json"
[ ! -s "$D/stderr" ] || fail "--quiet printed: $(cat "$D/stderr")"
wav_ok "$D/pluck/sound.wav"
"$CMAKE" -DFILE="$D/pluck/synth.json" -DSAMPLES=4410 -DCHANNELS=2 -DSTRIKE=OFF -P "$CS" || fail "synth.json check (pluck)"
grep -q '"count": 20,' "$D/pluck/synth.json" || fail "audio.modes = 20 not used: $(grep modes "$D/pluck/synth.json")"
grep -q '"format": "pcm24"' "$D/pluck/synth.json" || fail "format not pcm24"
# The bridge force: one channel whatever the pickups; a finer mesh has no discretisation note.
run 0 "$L" synth "$D/c4.toml" --out "$D/bridge" --set audio.duration=0.05 --set string.elements=200 \
  --set 'audio.pickups=[0.3, 0.7]' --set audio.quantity=bridge-force --set audio.modes=10
"$CMAKE" -DFILE="$D/bridge/synth.json" -DSAMPLES=2205 -DCHANNELS=1 -DSTRIKE=ON -P "$CS" || fail "synth.json check (bridge)"
grep -q 'note:' "$D/stderr" && fail "unexpected note: $(cat "$D/stderr")"
# Order 2: the axial bridge force (zero at order 1), the coupling terms reported.
run 0 "$L" synth "$D/c4.toml" --quiet --out "$D/order2" --set audio.duration=0.05 \
  --set synth.order=2 --set audio.quantity=axial-bridge-force --set audio.oversampling=2
"$CMAKE" -DFILE="$D/order2/synth.json" -DSAMPLES=2205 -DCHANNELS=1 -DSTRIKE=ON -P "$CS" || fail "synth.json check (order 2)"
grep -q '"order": 2,' "$D/order2/synth.json" || fail "order 2 not reported"
grep -Eq '"terms": [1-9][0-9]*' "$D/order2/synth.json" || fail "no coupling terms: $(grep second_order "$D/order2/synth.json")"
run 0 "$L" synth "$D/c4.toml" --quiet --out "$D/order1" --set audio.duration=0.05 --set audio.quantity=axial-bridge-force
grep -q '"peak": 0,' "$D/order1/synth.json" || fail "order 1 axial force not zero: $(grep peak "$D/order1/synth.json")"
grep -q '"second_order": null' "$D/order1/synth.json" || fail "order 1 reports second-order terms"
run 2 "$L" synth --set synth.order=3 --out "$D/bad"
stderr_is_error "synth\.order"
# More sound than a WAV file holds (2^30 samples): exit 2 naming the key, no allocation.
for d in 1e300 1e5; do
  run 2 "$L" synth --set audio.duration=$d --out "$D/bad"
  stderr_is_error "audio\.duration = (1e\+300|100000) s is .* above the 1073741824 a WAV file holds"
done
# A force file relative to the config's folder.
printf 'time,force\n0,0\n0.001,1\n0.002,0\n' > "$D/hit.csv"
run 0 "$L" synth "$D/c4.toml" --quiet --out "$D/file" --set audio.duration=0.05 \
  --set 'excitation={type="force-file", position=0.3, file="hit.csv"}'
wav_ok "$D/file/sound.wav"
# Bad input: exit 2, the key named.
run 2 "$L" synth --set audio.mods=10 --out "$D/bad"
stderr_is_error "unknown key 'audio\.mods' \(did you mean 'audio\.modes'\?\)"
run 2 "$L" synth --set audio.sample_rate=22050 --out "$D/bad"
stderr_is_error "audio\.sample_rate"
run 2 "$L" synth --set audio.modes=-3 --out "$D/bad"
stderr_is_error "audio\.modes"
run 2 "$L" synth --set excitation.hammer_mass=-1 --out "$D/bad"
stderr_is_error "excitation\.hammer_mass"
run 2 "$L" synth "$D/c4.toml" --set 'excitation={type="force-file", position=0.3, file="missing.csv"}' --out "$D/bad"
stderr_is_error "missing\.csv"
[ ! -e "$D/bad/synth.json" ] || fail "synth.json written for bad input"
]=])

  # A file name with a quote and a backslash: the WAV is written under that
  # name and synth.json / summary.json stay valid JSON that give it back
  # (read with CMake's own JSON parser).
  file(WRITE ${_cli_dir}/cli_check_file_name.cmake [=[
# cmake -DFILE=x.json -DNAME=name.txt [-DJSON_PATH=audio] -P cli_check_file_name.cmake
file(READ "${FILE}" json)
file(READ "${NAME}" expected)
string(JSON got ERROR_VARIABLE err GET "${json}" ${JSON_PATH} file)
if(err)
  message(FATAL_ERROR "${FILE}: not valid JSON or no file: ${err}")
endif()
if(NOT got STREQUAL expected)
  message(FATAL_ERROR "${FILE}: file is [${got}], expected [${expected}]")
endif()
]=])
  liebeam_cli_test(json_escapes_file_name [=[
CF="${CHECK%/*}/cli_check_file_name.cmake"
printf '%s' 'we"ird\name.wav' > "$D/name.txt"
run 0 "$L" synth --quiet --out "$D/synth" --set audio.duration=0.01 --set string.elements=20 \
  --set "audio.file='we\"ird\\name.wav'"
[ -s "$D/synth/we\"ird\\name.wav" ] || fail "WAV not written under its name: $(ls "$D/synth")"
"$CMAKE" -DFILE="$D/synth/synth.json" -DNAME="$D/name.txt" -P "$CF" || fail "synth.json"
run 0 "$L" simulate --quiet --out "$D/sim" --set audio.duration=0.001 \
  --set "audio.file='we\"ird\\name.wav'"
"$CMAKE" -DFILE="$D/sim/summary.json" -DNAME="$D/name.txt" -DJSON_PATH=audio -P "$CF" || fail "summary.json"
]=])
endif()
