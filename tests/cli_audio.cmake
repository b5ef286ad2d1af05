# CLI tests of `liebeam simulate` with [audio] (the nonlinear string heard at
# its pickups; excitation.hpp), label cli, with the helpers of cli.cmake
# (included before this file). The WAV is read back by liebeam_wav_check
# (liebeam::read_wav): "sample_rate channels frames peak".

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  add_executable(liebeam_wav_check ${CMAKE_CURRENT_SOURCE_DIR}/wav_check_tool.cpp)
  target_link_libraries(liebeam_wav_check PRIVATE liebeam::liebeam)
  target_compile_options(liebeam_wav_check PRIVATE ${LIEBEAM_WARNINGS})
  # A fixed path: the scripts are written by file(WRITE), without generator expressions.
  set_target_properties(liebeam_wav_check PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${_cli_dir})
  set(_wav_check ${_cli_dir}/liebeam_wav_check)

  liebeam_cli_test(default_wav "
# The built-in default (piano-c4: strike, energy-momentum, 44.1 kHz) writes a
# readable WAV of rate x duration samples, finite and not silent, and
# summary.json's audio object.
run 0 \"\$L\" simulate --quiet --set audio.duration=0.02 --out \"\$D/out\"
summary \"\$D/out/summary.json\" ok
info=\$('${_wav_check}' \"\$D/out/sound.wav\") || fail \"sound.wav unreadable\"
set -- \$info
[ \"\$1\" = 44100 ] || fail \"sample rate \$1\"
[ \"\$2\" = 1 ] || fail \"channels \$2\"
[ \"\$3\" = 882 ] || fail \"frames \$3, expected 44100 x 0.02 = 882\"
awk -v p=\"\$4\" 'BEGIN { exit !(p > 0.5 && p <= 1) }' || fail \"peak \$4 (normalised to -1 dBFS expected)\"
for key in sample_rate oversampling samples channels quantity pickups peak scale real_time_factor hammer; do
  \"\$CMAKE\" -DFILE=\"\$D/out/summary.json\" -DKEY=\$key -P '${_cli_dir}/cli_check_key.cmake' || fail \"summary.json: audio.\$key\"
done
grep -Eq '\"samples\": 882' \"\$D/out/summary.json\" || fail \"summary.json: samples\"
grep -Eq '\"max_force\": [1-9]' \"\$D/out/summary.json\" || fail \"summary.json: hammer max_force\"
# The axial bridge force: one channel whatever the pickups, not silent.
run 0 \"\$L\" simulate --quiet --set audio.duration=0.005 --set audio.quantity=axial-bridge-force --set 'audio.pickups=[0.3, 0.7]' --out \"\$D/axial\"
info=\$('${_wav_check}' \"\$D/axial/sound.wav\") || fail \"axial sound.wav unreadable\"
set -- \$info
[ \"\$2\" = 1 ] || fail \"axial: channels \$2\"
awk -v p=\"\$4\" 'BEGIN { exit !(p > 0.5 && p <= 1) }' || fail \"axial: peak \$4\"
")

  file(WRITE ${_cli_dir}/cli_check_key.cmake [=[
# cmake -DFILE=summary.json -DKEY=k -P cli_check_key.cmake: audio.KEY exists.
file(READ "${FILE}" json)
string(JSON value ERROR_VARIABLE err GET "${json}" audio ${KEY})
if(err)
  message(FATAL_ERROR "${FILE}: missing audio.${KEY}: ${err}")
endif()
]=])

  liebeam_cli_test(audio_bad_input [=[
# [audio] sets the time step and the duration: integrator.dt is refused, by name.
run 2 "$L" simulate --set integrator.dt=1e-5 --out "$D/out"
stderr_is_error "integrator\.dt.*is set by \[audio\]"
run 2 "$L" simulate --set integrator.duration=1 --out "$D/out"
stderr_is_error "integrator\.duration.*is set by \[audio\]"
# Physical losses have no time-domain form in the nonlinear string.
"$L" example piano-c4 | sed 's/^model = "t60".*/model = "physical"/; /^t60/d' > "$D/phys.toml"
run 2 "$L" simulate "$D/phys.toml" --out "$D/out"
stderr_is_error 'physical.*not supported'
]=])
endif()
