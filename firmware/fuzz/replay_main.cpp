// A main() for the fuzz targets without libFuzzer (any compiler): runs
// LLVMFuzzerTestOneInput on every file given (directories: every file in
// them, sorted), then, with --mutate N, on N deterministic mutations of each
// (byte flips, insertions, deletions, truncations; fixed seed). This is the
// regression run of the committed corpus and crash reproducers inside ctest;
// `make fuzz` does the coverage-guided search with libFuzzer.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
extern "C" __attribute__((weak)) int LLVMFuzzerInitialize(int*, char***);

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  long mutations = 0;
  std::vector<fs::path> files;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--mutate") == 0 && i + 1 < argc) {
      mutations = std::strtol(argv[++i], nullptr, 10);
      continue;
    }
    const fs::path p(argv[i]);
    if (fs::is_directory(p)) {
      std::vector<fs::path> in;
      for (const auto& e : fs::directory_iterator(p))
        if (e.is_regular_file()) in.push_back(e.path());
      std::sort(in.begin(), in.end());
      files.insert(files.end(), in.begin(), in.end());
    } else if (fs::is_regular_file(p)) {
      files.push_back(p);
    } else {
      std::fprintf(stderr, "replay: no such file or directory: %s\n", argv[i]);
      return 2;
    }
  }
  if (files.empty()) {
    std::fprintf(stderr, "replay: no input files\n");
    return 2;
  }
  if (LLVMFuzzerInitialize) LLVMFuzzerInitialize(&argc, &argv);
  std::mt19937_64 rng(12345);
  long runs = 0;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    const std::vector<std::uint8_t> seed((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    LLVMFuzzerTestOneInput(seed.data(), seed.size());
    ++runs;
    for (long m = 0; m < mutations; ++m) {
      std::vector<std::uint8_t> v = seed;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t n = v.size();
        switch (rng() % 4) {
          case 0: if (n) v[rng() % n] ^= static_cast<std::uint8_t>(1u << (rng() % 8)); break;
          case 1: v.insert(v.begin() + static_cast<long>(n ? rng() % (n + 1) : 0), static_cast<std::uint8_t>(rng())); break;
          case 2: if (n) v.erase(v.begin() + static_cast<long>(rng() % n)); break;
          default: if (n) v.resize(rng() % n); break;
        }
      }
      LLVMFuzzerTestOneInput(v.data(), v.size());
      ++runs;
    }
  }
  std::printf("replay: %ld inputs from %zu files, no finding\n", runs, files.size());
  return 0;
}
