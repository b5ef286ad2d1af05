# Writes the built-in example configs as C++ initialisers {name, text},
# one per line, for src/config.cpp's table (liebeam example NAME):
#   cmake -DOUT=file.inc -DDIR=examples -DNAMES=a,b,c -P embed_examples.cmake
# NAMES gives the order of `liebeam example --list`; DIR/<name>.toml the text.
string(REPLACE "," ";" names "${NAMES}")
set(text "// Generated from examples/*.toml by cmake/embed_examples.cmake; do not edit.\n")
foreach(name IN LISTS names)
  file(READ "${DIR}/${name}.toml" body)
  string(FIND "${body}" ")liebeam_toml\"" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "${DIR}/${name}.toml contains the raw-string delimiter )liebeam_toml\"")
  endif()
  string(APPEND text "{\"${name}\", R\"liebeam_toml(${body})liebeam_toml\"},\n")
endforeach()
file(WRITE "${OUT}.tmp" "${text}")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
