// The libFuzzer entry point every target in this folder defines; the same
// source links either with libFuzzer (-DFLATMPC_FUZZ=ON, clang) or with
// corpus_main.cpp, which replays corpus files as a normal ctest.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
