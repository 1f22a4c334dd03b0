# libFuzzer targets (CARGOTWIN_FUZZ=ON, clang): one per parser that reads what users or other actors
# hand the twin. Each accepts any bytes; an input error must come out as hold::InputError (the QAK
# line parser: as a ParseError value), anything else (a crash, another exception, a sanitizer report, a hang) is a finding.
#   ./build-fuzz/fuzz_scenario -max_total_time=60 tests/fuzz/corpus/scenario   (see scripts/fuzz.sh)
foreach(t scenario layout products payload qakline)
  add_executable(fuzz_${t} ${t}_fuzz.cpp)
  cargotwin_target_options(fuzz_${t})
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_scenario PRIVATE cargotwin::scenarios)
target_link_libraries(fuzz_products PRIVATE cargotwin::scenarios)
target_link_libraries(fuzz_layout PRIVATE cargotwin::hold)
target_link_libraries(fuzz_payload PRIVATE cargotwin::hold)
target_link_libraries(fuzz_qakline PRIVATE cargotwin::wire)
