#include "flatmpc/index/store.hpp"

#include "flatmpc/index/checksum_text.hpp"

#include "flatmpc/index/atomic_file.hpp"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace flatmpc::index {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the store codec writes host doubles; port it for big-endian hosts");

constexpr char kMagic[8] = {'F', 'M', 'P', 'C', 'S', 'T', 'O', 'R'};
constexpr std::uint32_t kEndianMarker = 0x01020304;
constexpr std::size_t kHeaderBytes = 48;
constexpr double kBoxGrid = 65535.0;

class Writer {
 public:
  void u8(std::uint8_t v) { buf_.push_back(v); }
  void u16(std::uint16_t v) { raw(&v, 2); }
  void u32(std::uint32_t v) { raw(&v, 4); }
  void u64(std::uint64_t v) { raw(&v, 8); }
  void f64(double v) { raw(&v, 8); }
  void varint(std::uint64_t v) {
    while (v >= 0x80) {
      buf_.push_back(static_cast<std::uint8_t>(v | 0x80));
      v >>= 7;
    }
    buf_.push_back(static_cast<std::uint8_t>(v));
  }
  void matrix(const Eigen::MatrixXd& m) {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c) f64(m(r, c));
  }
  void ids(const std::vector<int>& v) {  // sorted: delta coded
    varint(v.size());
    int prev = 0;
    for (int x : v) {
      varint(static_cast<std::uint64_t>(x - prev));
      prev = x;
    }
  }
  std::vector<std::uint8_t>& bytes() { return buf_; }

 private:
  void raw(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    buf_.insert(buf_.end(), b, b + n);
  }
  std::vector<std::uint8_t> buf_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  bool ok() const { return ok_; }
  bool at_end() const { return pos_ == b_.size(); }
  void fail() { ok_ = false; }
  template <typename T>
  T fixed() {
    T v{};
    if (pos_ + sizeof(T) > b_.size()) {
      ok_ = false;
      return v;
    }
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  double f64() { return fixed<double>(); }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= b_.size()) break;
      const std::uint8_t byte = b_[pos_++];
      v |= static_cast<std::uint64_t>(byte & 0x7f) << shift;
      if (!(byte & 0x80)) return v;
    }
    ok_ = false;
    return 0;
  }
  // A count that must fit the remaining bytes at min_bytes each.
  std::size_t count(std::size_t min_bytes, std::size_t limit) {
    const std::uint64_t n = varint();
    if (!ok_ || n > limit || n * std::max<std::size_t>(min_bytes, 1) > b_.size() - pos_) {
      ok_ = false;
      return 0;
    }
    return static_cast<std::size_t>(n);
  }
  Eigen::MatrixXd matrix(Eigen::Index rows, Eigen::Index cols) {
    Eigen::MatrixXd m(rows, cols);
    for (Eigen::Index r = 0; r < rows; ++r)
      for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = f64();
    return m;
  }
  std::vector<int> ids(int limit) {
    const std::size_t n = count(1, static_cast<std::size_t>(limit));
    std::vector<int> v(n);
    std::uint64_t acc = 0;
    for (std::size_t i = 0; i < n && ok_; ++i) {
      const std::uint64_t d = varint();
      if (i > 0 && d == 0) ok_ = false;  // strictly increasing
      acc += d;
      if (acc >= static_cast<std::uint64_t>(limit)) ok_ = false;
      v[i] = static_cast<int>(acc);
    }
    return v;
  }
  std::string str(std::size_t limit) {
    const std::size_t n = count(1, limit);
    if (!ok_) return {};
    std::string s(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    return s;
  }

 private:
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

Error corrupt(const std::string& what) {
  return make_error(ErrorCode::kCorrupt, what);
}

// The parameter box of X (the config only allows boxes).
void domain_box(const Polytope& X, Eigen::VectorXd* lo, Eigen::VectorXd* hi) {
  Eigen::VectorXd l, u;
  X.axis_bounds(&l, &u);
  *lo = l.cwiseMax(-1e300);
  *hi = u.cwiseMin(1e300);
}

double decode_grid(double lo, double span, double q) {
  return lo + q * (span / kBoxGrid);
}

void write_polytope(Writer& w, const Polytope& p) {
  w.varint(p.rows());
  for (int r = 0; r < p.rows(); ++r) {
    for (int c = 0; c < p.dim(); ++c) w.f64(p.H(r, c));
    w.f64(p.h(r));
  }
}

Polytope read_polytope(Reader& rd, int dim) {
  Polytope p;
  const std::size_t rows = rd.count(8 * (dim + 1), 100000);
  p.H.resize(static_cast<Eigen::Index>(rows), dim);
  p.h.resize(static_cast<Eigen::Index>(rows));
  for (std::size_t r = 0; r < rows && rd.ok(); ++r) {
    for (int c = 0; c < dim; ++c) p.H(r, c) = rd.f64();
    p.h(r) = rd.f64();
  }
  return p;
}

bool finite(const Eigen::MatrixXd& m) {
  return m.allFinite();
}

// A matrix with its shape (rows, cols as varints, then row-major doubles).
void write_sized(Writer& w, const Eigen::MatrixXd& m) {
  w.varint(static_cast<std::uint64_t>(m.rows()));
  w.varint(static_cast<std::uint64_t>(m.cols()));
  w.matrix(m);
}

Eigen::MatrixXd read_sized(Reader& rd) {
  const std::size_t rows = rd.count(0, kMaxConstraints * 4);
  const std::size_t cols = rd.count(0, kMaxConstraints * 4);
  if (!rd.ok() || rows * cols > 4'000'000) {
    rd.fail();
    return {};
  }
  return rd.matrix(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
}

// The problem section of a version-2 store: the kind, the name and the
// problem's source data, each matrix with its shape.
void write_general(Writer& w, const GeneralProblem& g) {
  w.u8(static_cast<std::uint8_t>(g.kind));
  w.varint(g.name.size());
  for (char c : g.name) w.u8(static_cast<std::uint8_t>(c));
  if (g.kind == ProblemKind::kLti) {
    const LtiProblem& l = g.lti;
    for (const Eigen::MatrixXd* m : {&l.A, &l.B, &l.Q, &l.R, &l.P, &l.terminal_H})
      write_sized(w, *m);
    for (const Eigen::VectorXd* v : {&l.xmin, &l.xmax, &l.umin, &l.umax, &l.terminal_h})
      write_sized(w, *v);
    w.varint(static_cast<std::uint64_t>(l.N));
    w.u8(l.riccati ? 1 : 0);
    return;
  }
  const MpqpProblem& p = g.mpqp;
  for (const Eigen::MatrixXd* m : {&p.H, &p.F, &p.A, &p.B, &p.Ath}) write_sized(w, *m);
  for (const Eigen::VectorXd* v : {&p.f, &p.b, &p.thmin, &p.thmax, &p.bth}) write_sized(w, *v);
  w.varint(static_cast<std::uint64_t>(p.outputs));
}

Eigen::VectorXd read_sized_vector(Reader& rd) {
  Eigen::MatrixXd m = read_sized(rd);
  if (m.cols() != 1 && m.size() > 0) rd.fail();
  return m.size() > 0 ? Eigen::VectorXd(m.col(0)) : Eigen::VectorXd(0);
}

GeneralProblem read_general(Reader& rd) {
  GeneralProblem g;
  const std::uint8_t kind = rd.fixed<std::uint8_t>();
  if (kind != static_cast<std::uint8_t>(ProblemKind::kMpqp) &&
      kind != static_cast<std::uint8_t>(ProblemKind::kLti)) {
    rd.fail();
    return g;
  }
  g.kind = static_cast<ProblemKind>(kind);
  g.name = rd.str(4096);
  if (g.kind == ProblemKind::kLti) {
    LtiProblem& l = g.lti;
    for (Eigen::MatrixXd* m : {&l.A, &l.B, &l.Q, &l.R, &l.P, &l.terminal_H}) *m = read_sized(rd);
    for (Eigen::VectorXd* v : {&l.xmin, &l.xmax, &l.umin, &l.umax, &l.terminal_h})
      *v = read_sized_vector(rd);
    l.N = static_cast<int>(rd.count(0, kMaxDecisions));
    l.riccati = rd.fixed<std::uint8_t>() == 1;
    if (l.terminal_H.size() == 0) l.terminal_H.resize(0, l.A.rows());
    return g;
  }
  MpqpProblem& p = g.mpqp;
  for (Eigen::MatrixXd* m : {&p.H, &p.F, &p.A, &p.B, &p.Ath}) *m = read_sized(rd);
  for (Eigen::VectorXd* v : {&p.f, &p.b, &p.thmin, &p.thmax, &p.bth}) *v = read_sized_vector(rd);
  p.outputs = static_cast<int>(rd.count(0, kMaxDecisions));
  if (p.Ath.size() == 0) p.Ath.resize(0, p.thmin.size());
  return g;
}

// The regions' boxes, each bound on the 16-bit grid of the parameter box.
void write_regions(Writer& w, const std::vector<StoredRegion>& regions, const Polytope& domain) {
  Eigen::VectorXd dlo, dhi;
  domain_box(domain, &dlo, &dhi);
  w.varint(regions.size());
  for (const StoredRegion& r : regions) {
    w.ids(r.active);
    w.ids(r.facets);
    for (Eigen::Index d = 0; d < dlo.size(); ++d) {
      // The nearest grid point, moved one step outward when decoding it would
      // not contain the bound; a bound read from a store re-encodes as is.
      const double span = dhi(d) - dlo(d);
      double ql = std::clamp(std::round((r.lower(d) - dlo(d)) / span * kBoxGrid), 0.0, kBoxGrid);
      if (ql > 0 && decode_grid(dlo(d), span, ql) > r.lower(d)) ql -= 1;
      double qh = std::clamp(std::round((r.upper(d) - dlo(d)) / span * kBoxGrid), 0.0, kBoxGrid);
      if (qh < kBoxGrid && decode_grid(dlo(d), span, qh) < r.upper(d)) qh += 1;
      w.u16(static_cast<std::uint16_t>(ql));
      w.u16(static_cast<std::uint16_t>(qh));
    }
  }
}

// m constraint rows, candidate_rows ids, at most max_active of them active.
// An empty string, or what is wrong.
std::string read_regions(Reader& rd, std::size_t region_count, const Polytope& domain, int m,
                         int candidate_rows, int max_active, std::vector<StoredRegion>* out) {
  Eigen::VectorXd dlo, dhi;
  domain_box(domain, &dlo, &dhi);
  const auto dim = dlo.size();
  const std::size_t n = rd.count(2 + 4 * static_cast<std::size_t>(dim), 100'000'000);
  if (rd.ok() && n != region_count) return "store region count disagrees with its header";
  out->resize(n);
  for (std::size_t i = 0; i < n && rd.ok(); ++i) {
    StoredRegion& r = (*out)[i];
    r.active = rd.ids(m);
    r.facets = rd.ids(candidate_rows);
    if (static_cast<int>(r.active.size()) > max_active) rd.fail();
    r.lower.resize(dim);
    r.upper.resize(dim);
    for (Eigen::Index d = 0; d < dim; ++d) {
      const double span = dhi(d) - dlo(d);
      r.lower(d) = decode_grid(dlo(d), span, rd.fixed<std::uint16_t>());
      r.upper(d) = decode_grid(dlo(d), span, rd.fixed<std::uint16_t>());
    }
  }
  return rd.ok() && rd.at_end() ? "" : "store region section is malformed";
}

std::vector<std::uint8_t> with_header(std::vector<std::uint8_t> payload, std::uint32_t version,
                                      std::size_t regions) {
  Writer h;
  for (char c : kMagic) h.u8(static_cast<std::uint8_t>(c));
  h.u32(version);
  h.u32(kEndianMarker);
  h.u64(payload.size());
  h.u64(fnv1a64(payload));
  h.u64(regions);
  h.u64(0);
  std::vector<std::uint8_t> out = std::move(h.bytes());
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

}  // namespace

std::uint64_t fnv1a64(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::uint8_t b : bytes) h = (h ^ b) * 1099511628211ull;
  return h;
}

std::vector<std::uint8_t> encode_store(const StoreData& data) {
  if (data.kind != ProblemKind::kQuadcopter) {
    Writer w;
    write_general(w, data.general);
    auto q = condensed(data.general);
    write_regions(w, data.regions, q ? q.value().domain : Polytope{});
    return with_header(std::move(w.bytes()), kGeneralStoreFormatVersion, data.regions.size());
  }
  const Problem& p = data.problem;
  Writer w;
  w.varint(p.name.size());
  for (char c : p.name) w.u8(static_cast<std::uint8_t>(c));
  w.f64(p.model.Ts);
  w.f64(p.model.g);
  w.f64(p.model.Tmax);
  w.f64(p.model.eps_max);
  w.varint(p.sv.s1);
  w.varint(p.sv.s2);
  w.varint(p.sv.vertices.rows());
  w.matrix(p.sv.vertices);
  write_polytope(w, p.sv.facets);
  w.varint(p.mpc.Np);
  w.matrix(p.mpc.Q);
  w.matrix(p.mpc.R);
  write_polytope(w, p.mpc.X);
  w.u8(p.mpc.terminal_cost == TerminalCost::kRiccati ? 1 : 0);
  w.matrix(p.mpc.P);
  write_polytope(w, p.mpc.terminal_set);

  write_regions(w, data.regions, p.mpc.X);
  return with_header(std::move(w.bytes()), kStoreFormatVersion, data.regions.size());
}

Result<StoreData> decode_store(std::span<const std::uint8_t> bytes, StoreFileInfo* info) {
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), kMagic, 8) != 0) {
    return corrupt("not a flatmpc store (bad magic)");
  }
  Reader hd(bytes.subspan(8, kHeaderBytes - 8));
  const auto version = hd.fixed<std::uint32_t>();
  const auto endian = hd.fixed<std::uint32_t>();
  const auto payload_bytes = hd.fixed<std::uint64_t>();
  const auto checksum = hd.fixed<std::uint64_t>();
  const auto region_count = hd.fixed<std::uint64_t>();
  if (endian != kEndianMarker) return corrupt("store written with another byte order");
  if (region_count == 0) return corrupt("the store has no regions");
  if (version != kStoreFormatVersion && version != kGeneralStoreFormatVersion) {
    return corrupt("store format version " + std::to_string(version) + ", this flatmpc reads " +
                   std::to_string(kStoreFormatVersion) + " and " +
                   std::to_string(kGeneralStoreFormatVersion) + " (rebuild it with flatmpc build)");
  }
  if (payload_bytes != bytes.size() - kHeaderBytes) {
    return corrupt("store truncated or padded: header says " + std::to_string(payload_bytes) +
                   " payload bytes, file has " + std::to_string(bytes.size() - kHeaderBytes));
  }
  const auto payload = bytes.subspan(kHeaderBytes);
  if (fnv1a64(payload) != checksum) return corrupt("store checksum mismatch (corrupted file)");

  Reader rd(payload);
  StoreData data;
  if (info) {
    info->bytes = bytes.size();
    info->checksum = checksum;
    info->version = version;
  }
  if (version == kGeneralStoreFormatVersion) {
    data.general = read_general(rd);
    if (!rd.ok()) return corrupt("store problem section is malformed");
    data.kind = data.general.kind;
    auto q = condensed(data.general);
    if (!q) return corrupt("store problem section holds an invalid problem: " + q.error().message);
    const int m = q.value().num_constraints();
    const int candidate_rows = m + q.value().domain.rows();
    const std::string bad = read_regions(rd, region_count, q.value().domain, m, candidate_rows,
                                         q.value().num_decisions(), &data.regions);
    if (!bad.empty()) return corrupt(bad);
    return data;
  }
  Problem& p = data.problem;
  p.name = rd.str(4096);
  p.model.Ts = rd.f64();
  p.model.g = rd.f64();
  p.model.Tmax = rd.f64();
  p.model.eps_max = rd.f64();
  p.sv.s1 = static_cast<int>(rd.varint());
  p.sv.s2 = static_cast<int>(rd.varint());
  const std::size_t nv = rd.count(24, 1000000);
  p.sv.vertices = rd.matrix(static_cast<Eigen::Index>(nv), kInputDim);
  p.sv.facets = read_polytope(rd, kInputDim);
  p.mpc.Np = static_cast<int>(rd.varint());
  p.mpc.Q = rd.matrix(kStateDim, kStateDim);
  p.mpc.R = rd.matrix(kInputDim, kInputDim);
  p.mpc.X = read_polytope(rd, kStateDim);
  const std::uint8_t tc = rd.fixed<std::uint8_t>();
  p.mpc.terminal_cost = tc == 1 ? TerminalCost::kRiccati : TerminalCost::kNone;
  p.mpc.P = rd.matrix(kStateDim, kStateDim);
  p.mpc.terminal_set = read_polytope(rd, kStateDim);
  if (!rd.ok()) return corrupt("store problem section is malformed");
  if (tc > 1 || p.mpc.Np < 1 || p.mpc.Np > 20 || !(p.model.Ts > 0) || !(p.model.g > 0) ||
      !(p.model.Tmax > p.model.g) || !(p.model.eps_max > 0 && p.model.eps_max < 1.6) ||
      !finite(p.mpc.Q) || !finite(p.mpc.R) || !finite(p.mpc.P) || !finite(p.mpc.X.H) ||
      !finite(p.mpc.X.h) || !finite(p.sv.facets.H) || !finite(p.sv.facets.h) ||
      !finite(p.sv.vertices) || p.sv.facets.rows() == 0 || p.mpc.X.rows() == 0) {
    return corrupt("store problem section holds invalid values");
  }
  const int m = p.mpc.Np * (p.sv.facets.rows() + p.mpc.X.rows()) + p.mpc.terminal_set.rows();
  const int candidate_rows = m + p.mpc.X.rows();
  if (p.mpc.X.dim() != kStateDim) return corrupt("store problem section holds invalid values");
  const std::string bad = read_regions(rd, region_count, p.mpc.X, m, candidate_rows,
                                       kInputDim * p.mpc.Np, &data.regions);
  if (!bad.empty()) return corrupt(bad);
  return data;
}

Result<StoreFileInfo> write_store(const std::string& path, const StoreData& data) {
  const std::vector<std::uint8_t> bytes = encode_store(data);
  const Status written = write_file_atomically(
      path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  if (!written) return written.error();
  StoreFileInfo info;
  info.bytes = bytes.size();
  info.checksum = fnv1a64(std::span(bytes).subspan(kHeaderBytes));
  info.version =
      data.kind == ProblemKind::kQuadcopter ? kStoreFormatVersion : kGeneralStoreFormatVersion;
  return info;
}

Result<StoreData> read_store(const std::string& path, StoreFileInfo* info) {
  // Only a regular file of bounded size: a directory made the stream throw,
  // a FIFO blocked and /dev/zero read for ever.
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st))
    return make_error(ErrorCode::kIo, path + ": cannot open (no such file)");
  if (!std::filesystem::is_regular_file(st))
    return make_error(ErrorCode::kIo, path + ": not a regular file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(ErrorCode::kIo, path + ": cannot read its size");
  if (size > kMaxStoreBytes)
    return make_error(ErrorCode::kCorrupt, path + ": " + std::to_string(size) +
                                               " bytes, more than a store may have (" +
                                               std::to_string(kMaxStoreBytes) + ")");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return make_error(ErrorCode::kIo, path + ": cannot open");
    const std::size_t got = bytes.empty() ? 0 : std::fread(bytes.data(), 1, bytes.size(), f);
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed || got != bytes.size()) return make_error(ErrorCode::kIo, path + ": read failed");
  }
  auto r = decode_store(bytes, info);
  if (!r) return make_error(r.error().code, path + ": " + r.error().message);
  return r;
}

ProblemKind peek_store_kind(const std::string& path) {
  std::uint8_t head[kHeaderBytes + 1] = {};
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return ProblemKind::kQuadcopter;
  const std::size_t got = std::fread(head, 1, sizeof head, f);
  std::fclose(f);
  std::uint32_t version = 0;
  if (got < sizeof head || std::memcmp(head, kMagic, 8) != 0) return ProblemKind::kQuadcopter;
  std::memcpy(&version, head + 8, 4);
  if (version != kGeneralStoreFormatVersion) return ProblemKind::kQuadcopter;
  const std::uint8_t kind = head[kHeaderBytes];
  if (kind == static_cast<std::uint8_t>(ProblemKind::kMpqp)) return ProblemKind::kMpqp;
  if (kind == static_cast<std::uint8_t>(ProblemKind::kLti)) return ProblemKind::kLti;
  return ProblemKind::kQuadcopter;
}

std::string checksum_text(std::uint64_t checksum) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(checksum));
  return text;
}

}  // namespace flatmpc::index
