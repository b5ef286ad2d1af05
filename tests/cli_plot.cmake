# tools/plot.py (label cli): turns a run's outputs into PNGs. Needs Debian's
# python3-matplotlib (./dev installs it); the test fails, not skips, without it.

if(TARGET liebeam_cli AND COMMAND liebeam_cli_test)
  liebeam_cli_test(plot_tool "
P='${PROJECT_SOURCE_DIR}/tools/plot.py'
png() { [ \"$(head -c 8 \"$1\" | od -An -tx1 | tr -d ' \\n')\" = 89504e470d0a1a0a ] || fail \"$1 is not a PNG\"; }
run 0 \"$L\" example flying-beam
cp \"$D/stdout\" \"$D/flying.toml\"
run 0 \"$L\" simulate \"$D/flying.toml\" --quiet --set integrator.duration=0.05 --out \"$D/run\"
run 0 /usr/bin/python3 \"$P\" all \"$D/run\"
png \"$D/run/energy.png\"
png \"$D/run/shapes.png\"
grep -q 'energy.png' \"$D/stdout\" || fail 'plot.py did not print what it wrote'
# A WAV from modal synthesis, with the predicted partials of `modes`.
run 0 \"$L\" synth --quiet --set audio.duration=0.1 --out \"$D/synth\"
run 0 \"$L\" modes --quiet --count 8 --set string.elements=50 --out \"$D/synth\"
run 0 /usr/bin/python3 \"$P\" all \"$D/synth\"
png \"$D/synth/spectrum.png\"
png \"$D/synth/spectrogram.png\"
png \"$D/synth/pitch.png\"
mkdir -p \"$D/empty\"
run 2 /usr/bin/python3 \"$P\" energy \"$D/empty\"
grep -q 'energy.csv not found' \"$D/stderr\" || fail \"no clear error: $(cat \"$D/stderr\")\"
run 2 /usr/bin/python3 \"$P\" spectrum \"$D/empty\"
grep -q 'no \\*.wav' \"$D/stderr\" || fail \"no clear error: $(cat \"$D/stderr\")\"
")
endif()
