# CLI tests: drive the built `liebeam` executable (target liebeam_cli) through
# bash scripts generated into the build tree, label "cli". Each test works in
# its own folder ${CMAKE_CURRENT_BINARY_DIR}/cli/<name> (wiped at its start)
# and checks exit codes, the one-line error messages and the output files.
# summary.json is parsed with CMake's own JSON reader (cli_check_summary.cmake,
# generated below) so that no JSON tool is needed on the machine.
#
#   ctest --test-dir <build> -L cli --output-on-failure

if(TARGET liebeam_cli)
  find_program(LIEBEAM_BASH bash REQUIRED)
  set(_cli_dir ${CMAKE_CURRENT_BINARY_DIR}/cli)
  file(MAKE_DIRECTORY ${_cli_dir})

  # ---------------------------------------------------------------- helpers
  # SANITIZED=1 in a -fsanitize build (tests that time themselves shorten
  # their runs; the MPI libraries' own leaks are not reported).
  if(LIEBEAM_SANITIZE)
    set(_sanitized 1)
  else()
    set(_sanitized 0)
  endif()
  file(WRITE ${_cli_dir}/cli_lib.sh "SANITIZED=${_sanitized}\n")
  file(APPEND ${_cli_dir}/cli_lib.sh [=[
# Sourced by every CLI test: $1 liebeam, $2 work dir, $3 cmake, $4 summary checker.
set -u
L="$1"; D="$2"; CMAKE="$3"; CHECK="$4"
rm -rf "$D" && mkdir -p "$D" || exit 1
HEADER='t,kinetic,potential,dissipated,external_work,total,linear_x,linear_y,linear_z,angular_x,angular_y,angular_z'
fail() { echo "FAIL: $*" >&2; exit 1; }
# run CODE CMD...: runs CMD (stdout → $D/stdout, stderr → $D/stderr), demands exit CODE.
run() {
  local want=$1; shift
  "$@" >"$D/stdout" 2>"$D/stderr"
  local rc=$?
  if [ "$rc" -ne "$want" ]; then
    echo "--- stderr:" >&2; cat "$D/stderr" >&2
    fail "exit code $rc, expected $want: $*"
  fi
}
# stderr_is_error REGEX: stderr is exactly one line "liebeam: error: ..." matching REGEX.
stderr_is_error() {
  local n; n=$(wc -l < "$D/stderr")
  [ "$n" -eq 1 ] || { cat "$D/stderr" >&2; fail "stderr has $n lines, expected 1"; }
  grep -Eq '^liebeam: error: ' "$D/stderr" || { cat "$D/stderr" >&2; fail "stderr does not start with 'liebeam: error: '"; }
  grep -Eq -- "$1" "$D/stderr" || { cat "$D/stderr" >&2; fail "stderr does not match: $1"; }
}
# summary FILE STATUS: valid JSON with all the required fields and "status": STATUS.
summary() { "$CMAKE" -DFILE="$1" -DSTATUS="$2" -P "$CHECK" || fail "summary check of $1"; }
# flying_beam: writes the flying-beam example to $FB (the tests below that
# were written for it pass it explicitly; the built-in default is piano-c4).
FB="$D/flying-beam.toml"
flying_beam() { "$L" example flying-beam > "$FB" || fail "example flying-beam"; }
# csv_ok FILE FIELDS ROWS: FIELDS numeric fields per data row, ROWS data rows, complete last line.
csv_ok() {
  [ -s "$1" ] || fail "$1 missing or empty"
  [ "$(tail -c 1 "$1" | od -An -c | tr -d ' ')" = '\n' ] || fail "$1: last line not terminated"
  local rows; rows=$(($(wc -l < "$1") - 1))
  [ "$rows" -eq "$3" ] || fail "$1 has $rows data rows, expected $3"
  awk -F, -v n="$2" 'NR > 1 { if (NF != n) exit 1; for (i = 1; i <= NF; ++i)
      if ($i !~ /^-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?$/) exit 1 }' "$1" \
    || fail "$1: a row does not have $2 numeric fields"
}
]=])

  file(WRITE ${_cli_dir}/cli_check_summary.cmake [=[
# cmake -DFILE=summary.json -DSTATUS=ok|failed -P cli_check_summary.cmake
file(READ "${FILE}" json)
function(need)
  string(JSON value ERROR_VARIABLE err GET "${json}" ${ARGN})
  if(err)
    message(FATAL_ERROR "${FILE}: missing or invalid '${ARGN}': ${err}")
  endif()
  set(value "${value}" PARENT_SCOPE)
endfunction()
need(status)
if(NOT value STREQUAL STATUS)
  message(FATAL_ERROR "${FILE}: status is '${value}', expected '${STATUS}'")
endif()
foreach(key scheme map elements dt steps duration wall_seconds cpu_seconds threads failure nodes_final)
  need(${key})
endforeach()
need(threads)
if(value LESS 1)
  message(FATAL_ERROR "${FILE}: threads = ${value}")
endif()
foreach(key initial final max_rel_error mean_rel_error_first_tenth mean_rel_error_last_tenth
            final_dissipated final_external_work)
  need(energy ${key})
endforeach()
foreach(key linear_initial angular_initial linear_max_abs_change angular_max_abs_change)
  need(momentum ${key})
endforeach()
foreach(key max_residual max_iterations mean_iterations_per_step solve_seconds
            solve_seconds_per_step failed_steps)
  need(solver ${key})
endforeach()
need(elements)
set(elements ${value})
string(JSON nodes LENGTH "${json}" nodes_final)
math(EXPR expected "${elements} + 1")
if(NOT nodes EQUAL expected)
  message(FATAL_ERROR "${FILE}: nodes_final has ${nodes} entries, expected ${expected}")
endif()
string(JSON xyz LENGTH "${json}" nodes_final 0)
if(NOT xyz EQUAL 3)
  message(FATAL_ERROR "${FILE}: nodes_final[0] is not [x, y, z]")
endif()
need(solver failed_steps)
if(STATUS STREQUAL "failed")
  if(value EQUAL 0)
    message(FATAL_ERROR "${FILE}: failed run with solver.failed_steps = 0")
  endif()
  need(failure)
  if(NOT value MATCHES "step [0-9]+")
    message(FATAL_ERROR "${FILE}: failure message names no step: ${value}")
  endif()
elseif(NOT value EQUAL 0)
  message(FATAL_ERROR "${FILE}: ok run with solver.failed_steps = ${value}")
endif()
]=])

  # liebeam_cli_test(NAME SCRIPT): SCRIPT runs after cli_lib.sh.
  # liebeam_cli_test(NAME PREFIX SCRIPT) puts PREFIX (e.g. variables set
  # from CMake) before it.
  function(liebeam_cli_test name script)
    set(file ${_cli_dir}/${name}.sh)
    if(ARGC GREATER 2)
      set(script "${script}${ARGV2}")  # ARGV2 whole: a script's ';' must not split it
    endif()
    file(WRITE ${file} ". '${_cli_dir}/cli_lib.sh'\n${script}\n")
    # A sanitized build runs about 10× slower (./dev test-sanitize).
    set(timeout 60)
    if(LIEBEAM_SANITIZE)
      set(timeout 600)
    endif()
    add_test(NAME cli.${name}
             COMMAND ${LIEBEAM_BASH} ${file} $<TARGET_FILE:liebeam_cli> ${_cli_dir}/${name}
                     ${CMAKE_COMMAND} ${_cli_dir}/cli_check_summary.cmake)
    set_tests_properties(cli.${name} PROPERTIES LABELS cli TIMEOUT ${timeout})
  endfunction()

  # ---------------------------------------------------------------- tests
  liebeam_cli_test(version "
run 0 \"$L\" --version
grep -qx 'liebeam ${PROJECT_VERSION}' \"$D/stdout\" || fail \"--version printed: $(cat \"$D/stdout\")\"
")

  liebeam_cli_test(example_list [=[
run 0 "$L" example --list
grep -qx 'flying-beam' "$D/stdout" || fail "no flying-beam in the list"
grep -qx 'pinned-pendulum' "$D/stdout" || fail "no pinned-pendulum in the list"
run 0 "$L" example
grep -qx 'flying-beam' "$D/stdout" || fail "'example' without a name does not list"
run 2 "$L" example no-such-example
stderr_is_error "unknown example 'no-such-example' \(known: .*flying-beam"
]=])

  # The printed examples are valid configs: written to a file, they run.
  # docs/config.md is generated by `liebeam keys` from src/config_keys.cpp:
  # stale when they differ (regenerate: build/liebeam keys > docs/config.md).
  liebeam_cli_test(keys_reference "CONFIG_MD='${PROJECT_SOURCE_DIR}/docs/config.md'\n" [=[
run 0 "$L" keys
grep -q '^| `dt` | number | `1e-4` | > 0 |' "$D/stdout" || fail "integrator.dt row missing: $(grep dt "$D/stdout")"
cmp -s "$D/stdout" "$CONFIG_MD" || fail "docs/config.md is stale: regenerate it with 'liebeam keys > docs/config.md'"
]=])

  # Every file of examples/ is a built-in example, printed byte for byte by
  # `liebeam example NAME`, and runs as it is (the static ones too, given a
  # duration; the sound ones, whose [audio] sets the duration, for 2 ms).
  liebeam_cli_test(example_roundtrip "EXAMPLES='${PROJECT_SOURCE_DIR}/examples'\n" [=[
run 0 "$L" example flying-beam
cp "$D/stdout" "$D/flying.toml"
grep -q '^#' "$D/flying.toml" || fail "example is not commented"
run 0 "$L" simulate "$D/flying.toml" --quiet --set integrator.duration=0.02 --out "$D/flying"
summary "$D/flying/summary.json" ok
listed="$("$L" example --list | sort | tr '\n' ' ')"
files="$(cd "$EXAMPLES" && ls *.toml | sed 's/\.toml$//' | sort | tr '\n' ' ')"
[ "$listed" = "$files" ] || fail "examples/ has [$files], liebeam example --list [$listed]"
for f in "$EXAMPLES"/*.toml; do
  name="$(basename "$f" .toml)"
  "$L" example "$name" > "$D/$name.toml" || fail "example $name"
  cmp -s "$f" "$D/$name.toml" || fail "liebeam example $name differs from examples/$name.toml"
  if grep -q '^\[audio\]' "$f"; then short=audio.duration=0.002; else short=integrator.duration=0.02; fi
  "$L" simulate "$f" --quiet --set "$short" --out "$D/$name" 2>"$D/stderr"
  rc=$?
  [ "$rc" -eq 0 ] || { cat "$D/stderr" >&2; fail "examples/$name.toml: exit code $rc"; }
  summary "$D/$name/summary.json" ok
done
]=])

  liebeam_cli_test(simulate_outputs [=[
# flying-beam, 500 steps, a row every 10: 51 rows, 17 nodes.
flying_beam
run 0 "$L" simulate "$FB" --set integrator.duration=0.5 --set output.every=10 --out "$D/out"
[ "$(head -n 1 "$D/out/energy.csv")" = "$HEADER" ] || fail "energy.csv header: $(head -n 1 "$D/out/energy.csv")"
csv_ok "$D/out/energy.csv" 12 51
[ "$(head -n 1 "$D/out/trajectory.csv")" = 't,node,x,y,z,rx,ry,rz' ] || fail "trajectory.csv header"
csv_ok "$D/out/trajectory.csv" 8 $((51 * 17))
summary "$D/out/summary.json" ok
grep -q '"steps": 500,' "$D/out/summary.json" || fail "summary.json: steps != 500"
grep -Eq '"cpu_seconds": [0-9]' "$D/out/summary.json" || fail "summary.json: cpu_seconds"
grep -Eq '^liebeam: 500 steps' "$D/stderr" || fail "no end report on stderr: $(cat "$D/stderr")"
[ -z "$(ls "$D/out" | grep '\.tmp$')" ] || fail "temporary file left behind: $(ls "$D/out")"
]=])

  liebeam_cli_test(dissipated_column [=[
# A damped run: energy.csv's dissipated column grows, total = K + V + D - W on
# every row, and summary.json reports it.
flying_beam
run 0 "$L" simulate "$FB" --quiet --set damping.mass_proportional=0.5 --set integrator.duration=1 --set output.every=100 --out "$D/out"
csv_ok "$D/out/energy.csv" 12 11
awk -F, 'NR > 1 { if (($2 + $3 + $4 - $5) - $6 > 1e-9 * ($2 + $3) || $6 - ($2 + $3 + $4 - $5) > 1e-9 * ($2 + $3)) exit 1; d = $4; e = $2 + $3 }
         END { if (!(d > 0.2 * e)) exit 1 }' "$D/out/energy.csv" || fail "dissipated column: $(tail -n 1 "$D/out/energy.csv")"
summary "$D/out/summary.json" ok
grep -Eq '"final_dissipated": [1-9]' "$D/out/summary.json" || fail "summary.json: final_dissipated"
]=])

  liebeam_cli_test(default_run [=[
# The built-in default (piano-c4, the README's quick start) runs as is,
# shortened here to 0.02 s of sound; default_wav (cli_audio.cmake) checks its WAV.
run 0 "$L" simulate --quiet --set audio.duration=0.02 --out "$D/out"
[ ! -s "$D/stderr" ] || fail "--quiet but stderr: $(cat "$D/stderr")"
summary "$D/out/summary.json" ok
[ "$(head -n 1 "$D/out/energy.csv")" = "$HEADER" ] || fail "energy.csv header"
]=])

  liebeam_cli_test(json_and_quiet [=[
flying_beam
run 0 "$L" simulate "$FB" --json --quiet --set integrator.duration=0.05 --out "$D/out"
[ ! -s "$D/stderr" ] || fail "--quiet but stderr: $(cat "$D/stderr")"
cp "$D/stdout" "$D/printed.json"
summary "$D/printed.json" ok
cmp -s "$D/printed.json" "$D/out/summary.json" || fail "--json output differs from summary.json"
]=])

  liebeam_cli_test(out_overrides_output_dir [=[
flying_beam
cd "$D" || exit 1
run 0 "$L" simulate "$FB" --quiet --set integrator.duration=0.01 --set output.dir=from_config --out from_flag
[ -s from_flag/energy.csv ] || fail "--out ignored"
[ ! -e from_config ] || fail "output.dir used despite --out"
run 0 "$L" simulate "$FB" --quiet --set integrator.duration=0.01 --set output.dir=from_config
[ -s from_config/energy.csv ] || fail "output.dir ignored"
]=])

  liebeam_cli_test(unknown_key [=[
flying_beam
run 2 "$L" simulate "$FB" --set beam.lenght=3 --out "$D/out"
stderr_is_error "unknown key 'beam\.lenght' \(did you mean 'beam\.length'\?\)"
# From a file: the message gives file:line:column.
"$L" example flying-beam | sed 's/^length = /lenght = /' > "$D/bad.toml"
line=$(grep -n '^lenght = ' "$D/bad.toml" | cut -d: -f1)
[ -n "$line" ] || fail "could not prepare bad.toml"
run 2 "$L" simulate "$D/bad.toml" --out "$D/out"
stderr_is_error "bad\.toml:$line:1: unknown key 'beam\.lenght' \(did you mean 'beam\.length'\?\)"
[ ! -e "$D/out" ] || fail "output written for a bad config"
]=])

  liebeam_cli_test(bad_values [=[
flying_beam
run 2 "$L" simulate "$FB" --set beam.length=-1 --out "$D/out"
stderr_is_error "beam\.length = -1 violates length > 0"
run 2 "$L" simulate "$FB" --set beam.elements=0 --out "$D/out"
stderr_is_error "beam\.elements = 0 violates"
run 2 "$L" simulate "$FB" --set beam.elements=ten --out "$D/out"
stderr_is_error 'beam\.elements = "ten" must be an integer'
run 2 "$L" simulate "$FB" --set integrator.dt=0 --out "$D/out"
stderr_is_error "integrator\.dt = 0 violates dt > 0"
run 2 "$L" simulate "$FB" --set integrator.scheme=rk4 --out "$D/out"
stderr_is_error 'integrator\.scheme = "rk4" must be one of "explicit", "implicit", "energy-momentum"'
run 2 "$L" simulate "$FB" --set integrator.duration=nan --out "$D/out"
stderr_is_error "integrator\.duration = nan must be finite"
printf '[beam]\nlength = = 1\n' > "$D/syntax.toml"
run 2 "$L" simulate "$D/syntax.toml"
stderr_is_error "syntax\.toml:2:[0-9]+: "
run 2 "$L" simulate "$D/does-not-exist.toml"
stderr_is_error "does-not-exist\.toml: cannot read config file"
# Step counts beyond the ceiling (1e12) are refused before any file is
# written, naming the keys; the sound's duration names [audio]'s.
run 2 "$L" simulate "$FB" --set integrator.duration=1e16 --out "$D/huge"
stderr_is_error "integrator\.duration and integrator\.dt: duration / dt = 1e\+16 / 0\.001 = 1e\+19 steps exceeds the ceiling of 1e\+12 steps"
[ ! -e "$D/huge/summary.json" ] || fail "summary.json written for a refused step count"
run 2 "$L" simulate "$FB" --set integrator.dt=1e-300 --out "$D/huge"
stderr_is_error "integrator\.duration and integrator\.dt: .*exceeds the ceiling"
run 2 "$L" simulate --set audio.duration=1e9 --out "$D/huge"
stderr_is_error "audio\.duration"
# A duration that is not a whole number of steps: the end is stated.
run 0 "$L" simulate "$FB" --set integrator.duration=0.0105 --out "$D/half"
grep -q "note: integrator.duration = 0.0105 s is not a whole number of steps of 0.001 s: the run took 11 steps and ends at t = 0.011 s" "$D/stderr" || fail "no end-time note: $(cat "$D/stderr")"
grep -Eq '"time": 0\.01(1|0999999)' "$D/half/summary.json" || fail "summary.json time: $(grep '"time"' "$D/half/summary.json")"
]=])

  liebeam_cli_test(config_limits [=[
# Nesting and size are checked before the TOML parser runs (it recursed once
# per level and overflowed the stack near 100 000 levels): exit 2, the line.
python3 -c "print('.'.join(['a']*100000) + ' = 1')" > "$D/deep_key.toml"
run 2 "$L" simulate "$D/deep_key.toml"
stderr_is_error "deep_key\.toml:1: a key nested deeper than 64 levels"
python3 -c "print('[beam]'); print('x = ' + '['*100000 + ']'*100000)" > "$D/deep_value.toml"
run 2 "$L" simulate "$D/deep_value.toml"
stderr_is_error "deep_value\.toml:2: a value or table nested deeper than 64 levels"
python3 -c "print('[' + '.'.join(['t']*70000) + ']')" > "$D/deep_table.toml"
run 2 "$L" static "$D/deep_table.toml"
stderr_is_error "deep_table\.toml:1: a key nested deeper than 64 levels"
flying_beam
run 2 "$L" simulate "$FB" --set "beam.length=$(python3 -c "print('['*100000)")" --out "$D/out"
stderr_is_error "--set beam\.length=.*nested deeper than 64 levels"
# Dots inside strings, comments and numbers are not nesting.
printf '# a.b.c.d.e.f.g.h.i.j.k.l.m.n.o.p.q.r.s.t.u.v.w.x.y.z.a.b.c.d.e.f.g.h.i.j.k.l.m.n.o.p.q.r.s.t.u.v.w.x.y.z.a.b.c.d\n' > "$D/dots.toml"
cat "$FB" >> "$D/dots.toml"
run 0 "$L" simulate "$D/dots.toml" --quiet --set integrator.duration=0.002 --set "output.dir=\"$D/o.........................................................................\""
# A file that never ends is refused after 16 MiB, not read forever.
run 2 "$L" simulate /dev/zero
stderr_is_error "/dev/zero: the config file is larger than 16777216 bytes"
]=])

  liebeam_cli_test(unstable_time_step [=[
# Above the stable estimate (about 6.2e-3 s for flying-beam): refused, estimate given.
flying_beam
run 2 "$L" simulate "$FB" --set integrator.dt=0.01 --out "$D/out"
stderr_is_error "dt = 0\.01.*0\.0062[0-9]*"
# Allowed when forced (the input stage accepts it; a short run).
run 0 "$L" simulate "$FB" --quiet --set integrator.dt=0.0065 --set integrator.duration=0.013 --set integrator.allow_unstable_time_step=true --out "$D/forced"
]=])

  liebeam_cli_test(bad_usage [=[
run 2 "$L" simulate --bogus
stderr_is_error "--bogus"
run 2 "$L"
stderr_is_error "command is required"
run 2 "$L" frobnicate
stderr_is_error "frobnicate"
run 0 "$L" --help
grep -q simulate "$D/stdout" || fail "--help does not mention simulate"
flying_beam
run 2 "$L" simulate "$FB" --out /dev/null/cannot-be-a-dir
stderr_is_error "cannot create output directory '/dev/null/cannot-be-a-dir'"
]=])

  liebeam_cli_test(solver_failure [=[
# One iteration to 1e-16 cannot converge: exit 3, files valid, summary says failed.
flying_beam
run 3 "$L" simulate "$FB" --set integrator.max_iterations=1 --set integrator.tolerance=1e-16 --set output.every=1 --out "$D/out"
stderr_is_error "step [0-9]+.*residual.*to try: a smaller integrator\.dt \(now 0\.001 s\)"
summary "$D/out/summary.json" failed
[ "$(head -n 1 "$D/out/energy.csv")" = "$HEADER" ] || fail "energy.csv header"
rows=$(($(wc -l < "$D/out/energy.csv") - 1))
[ "$rows" -ge 1 ] || fail "energy.csv has no rows"
csv_ok "$D/out/energy.csv" 12 "$rows"
csv_ok "$D/out/trajectory.csv" 8 $((rows * 17))
grep -q '"failed_steps": 1' "$D/out/summary.json" || fail "failed_steps != 1"
]=])
endif()
