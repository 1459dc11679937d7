// The region store file (SPEC section 6): one file holding the problem it was
// built from and, per critical region, only what cannot be recomputed
// cheaply: its active set, the ids of its non-redundant half-spaces and its
// bounding box (quantised outward to 16 bits of the parameter box). H_i, h_i,
// the laws and the cost are rebuilt at load time from the active set by the
// same code the builder used (ActiveSetLaw).
//
// Layout (little-endian), see docs/store.md:
//   header, 48 bytes: magic "FMPCSTOR", u32 format version, u32 endianness
//   marker 0x01020304, u64 payload bytes, u64 payload FNV-1a-64 checksum,
//   u64 region count, u64 reserved (0);
//   payload: problem section, then the regions.
// A file is written to a temporary name and renamed, so readers see the old
// store or the new one, never half of one. The encoding holds no timestamps:
// the same regions give the same bytes.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "flatmpc/index/mpqp_problem.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc::index {

// Version 1 holds the quadcopter (SPEC section 1), version 2 a problem of
// another kind (SPEC section 13); each reader takes both.
inline constexpr std::uint32_t kStoreFormatVersion = 1;
inline constexpr std::uint32_t kGeneralStoreFormatVersion = 2;

struct StoredRegion {
  std::vector<int> active;  // sorted rows of G
  std::vector<int> facets;  // sorted candidate row ids (ActiveSetLaw)
  ParamVector lower;        // bounding box (contains the region)
  ParamVector upper;
};

struct StoreData {
  ProblemKind kind = ProblemKind::kQuadcopter;
  Problem problem;         // kQuadcopter
  GeneralProblem general;  // the other kinds
  std::vector<StoredRegion> regions;
};

struct StoreFileInfo {
  std::uint64_t bytes = 0;     // whole file
  std::uint64_t checksum = 0;  // FNV-1a-64 of the payload
  std::uint32_t version = 0;
};

// Serialises to bytes; boxes are rounded outward on the 16-bit grid.
std::vector<std::uint8_t> encode_store(const StoreData& data);
// Parses bytes; refuses a wrong magic, version or endianness, a truncated or
// corrupted payload (checksum), or inconsistent content, with one line.
Result<StoreData> decode_store(std::span<const std::uint8_t> bytes, StoreFileInfo* info = nullptr);

// Atomic write (temporary file in the same folder, flushed, then renamed).
Result<StoreFileInfo> write_store(const std::string& path, const StoreData& data);
// The largest store file read_store() accepts (the paper's Np = 5 store is
// 20 MB).
inline constexpr std::uint64_t kMaxStoreBytes = 1ull << 30;

Result<StoreData> read_store(const std::string& path, StoreFileInfo* info = nullptr);

// The kind of the store at path from its first bytes (a format-1 store is
// the quadcopter's), so that a command picks its loader; an unreadable or
// foreign file reads as kQuadcopter and that loader says what is wrong.
ProblemKind peek_store_kind(const std::string& path);

std::uint64_t fnv1a64(std::span<const std::uint8_t> bytes);

}  // namespace flatmpc::index
