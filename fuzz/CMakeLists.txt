# Fuzz targets (issue #7): the store loader, the TCP frame decoders, the HTTP
# body parsers, the client's decoder of HTTP answers and the configuration
# parser. Each *_fuzz.cpp defines
# LLVMFuzzerTestOneInput and is built twice:
#  - always, with corpus_main.cpp, as a ctest named fuzz_<target>_corpus that
#    replays the checked-in seed corpus and the regression inputs (so CI and
#    the sanitizer build exercise every target);
#  - with -DFLATMPC_FUZZ=ON (clang), as a libFuzzer binary fuzz_<target>;
#    scripts/fuzz.sh builds and runs them.
set(FLATMPC_FUZZ_TARGETS store_loader tcp_frame http_body http_answer config)
set(fuzz_libs_store_loader flatmpc::index)
set(fuzz_libs_tcp_frame flatmpc::api)
set(fuzz_libs_http_body flatmpc::api)
set(fuzz_libs_http_answer flatmpc::api)
set(fuzz_libs_config flatmpc::partition)

foreach(target IN LISTS FLATMPC_FUZZ_TARGETS)
  add_executable(fuzz_${target}_corpus ${target}_fuzz.cpp corpus_main.cpp)
  target_link_libraries(fuzz_${target}_corpus PRIVATE ${fuzz_libs_${target}})
  add_test(NAME fuzz_${target}_corpus
    COMMAND fuzz_${target}_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}
      ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
  set_tests_properties(fuzz_${target}_corpus PROPERTIES TIMEOUT 300)
  if(FLATMPC_FUZZ)
    add_executable(fuzz_${target} ${target}_fuzz.cpp)
    target_link_libraries(fuzz_${target} PRIVATE ${fuzz_libs_${target}})
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
