// The region store: encode/decode round trip, laws rebuilt at load equal to
// the builder's, refusal of corrupted, truncated, foreign and wrong-version
// files, and atomic writes.
#include "flatmpc/index/store.hpp"

#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/partition/builder.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

const partition::BuildResult& small_build() {
  static const partition::BuildResult built = [] {
    index::Problem p = testing::paper_problem();
    p.mpc.Np = 1;
    return partition::build_partition(p, {}).value();
  }();
  return built;
}

TEST(Store, RoundTripKeepsProblemRegionsAndBoxes) {
  const auto& data = small_build().data;
  const std::vector<std::uint8_t> bytes = index::encode_store(data);
  index::StoreFileInfo info;
  auto back = index::decode_store(bytes, &info);
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(info.bytes, bytes.size());
  EXPECT_EQ(info.version, index::kStoreFormatVersion);
  const index::StoreData& d = back.value();
  EXPECT_EQ(d.problem.name, data.problem.name);
  EXPECT_EQ(d.problem.mpc.Q, data.problem.mpc.Q);
  EXPECT_EQ(d.problem.sv.facets.H, data.problem.sv.facets.H);
  EXPECT_EQ(d.problem.mpc.X.h, data.problem.mpc.X.h);
  ASSERT_EQ(d.regions.size(), data.regions.size());
  for (size_t i = 0; i < d.regions.size(); ++i) {
    EXPECT_EQ(d.regions[i].active, data.regions[i].active);
    EXPECT_EQ(d.regions[i].facets, data.regions[i].facets);
    // Boxes are rounded outward: they still contain the built ones.
    // (An LP may put a box a hair outside the parameter box; the grid stops
    // at the parameter box, hence the 1e-9.)
    EXPECT_LE((d.regions[i].lower - data.regions[i].lower).maxCoeff(), 1e-9);
    EXPECT_LE((data.regions[i].upper - d.regions[i].upper).maxCoeff(), 1e-9);
    EXPECT_LE((d.regions[i].upper - data.regions[i].upper).cwiseAbs().maxCoeff(), 2e-4);
  }
  EXPECT_EQ(index::encode_store(d), bytes);  // deterministic bytes
}

TEST(Store, LoadedLawsEqualTheBuildersOnes) {
  const auto& data = small_build().data;
  auto mpc = index::ExplicitMpc::from_data(data);
  ASSERT_TRUE(mpc.ok());
  auto maps = index::MpqpMaps::create(index::condense(data.problem)).value();
  for (size_t i = 0; i < data.regions.size(); ++i) {
    const auto law = maps.law(data.regions[i].active).value();
    const index::Region& r = mpc.value().regions()[i];
    for (size_t k = 0; k < data.regions[i].facets.size(); ++k) {
      const int id = data.regions[i].facets[k];
      EXPECT_LE((r.H.row(k) - law.rows.row(id)).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LE(std::abs(r.h(k) - law.rhs(id)), 1e-12);
    }
    // The record keeps the first move as built, bit for bit.
    EXPECT_EQ(Eigen::MatrixXd(r.F), Eigen::MatrixXd(law.Fz.topRows<3>()));
    EXPECT_EQ(Eigen::VectorXd(r.mu), Eigen::VectorXd(law.fz.head<3>()));
    // At the box centre and a corner: the first move is F x + mu, the cost
    // the law's quadratic, and the plan solved on demand the law's plan.
    for (const index::StateVector& x :
         {index::StateVector((r.lower + r.upper) / 2), index::StateVector(r.lower)}) {
      const Eigen::VectorXd plan = law.Fz * x + law.fz;
      EXPECT_LE((r.first_move(x) - plan.head<3>()).cwiseAbs().maxCoeff(), 1e-12);
      // Rounding is relative to the terms summed, which cancel to J*.
      const double cost = x.dot(law.gamma * x) + law.alpha.dot(x) + law.beta;
      const double terms = x.cwiseAbs().dot(law.gamma.cwiseAbs() * x.cwiseAbs()) +
                           law.alpha.cwiseAbs().dot(x.cwiseAbs()) + std::abs(law.beta);
      EXPECT_NEAR(r.cost(x), cost, 1e-14 * terms);
      Eigen::VectorXd solved;
      mpc.value().plan_in(static_cast<int>(i), x, &solved);
      ASSERT_EQ(solved.size(), plan.size());
      EXPECT_LE((solved - plan).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_EQ(solved.head<3>(), r.first_move(x));
    }
  }
}

TEST(Store, RefusesDamagedFiles) {
  const std::vector<std::uint8_t> good = index::encode_store(small_build().data);
  auto expect_refused = [](std::vector<std::uint8_t> bytes, const std::string& what) {
    auto r = index::decode_store(bytes);
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_EQ(r.error().code, index::ErrorCode::kCorrupt) << what;
    EXPECT_EQ(r.error().message.find('\n'), std::string::npos);
  };
  auto flipped = good;
  flipped[good.size() / 2] ^= 0x40;
  expect_refused(flipped, "a flipped payload byte");
  expect_refused(std::vector<std::uint8_t>(good.begin(), good.end() - 7), "truncated");
  expect_refused(std::vector<std::uint8_t>(good.begin(), good.begin() + 20), "header only");
  auto version = good;
  version[8] = 99;
  expect_refused(version, "wrong version");
  auto magic = good;
  magic[0] = 'X';
  expect_refused(magic, "foreign file");
  expect_refused({}, "empty");
  index::StoreData none = small_build().data;
  none.regions.clear();
  expect_refused(index::encode_store(none), "no regions");
}

// Only a regular file is read: a directory made the stream throw (and a
// SIGHUP reload abort the server), a FIFO blocked, /dev/zero read for ever.
TEST(Store, ReadsOnlyRegularFiles) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flatmpc_store_kinds_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "a_directory");
  const std::string fifo = (dir / "a_fifo").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string& path :
       {(dir / "a_directory").string(), fifo, std::string("/dev/zero"), (dir / "none").string()}) {
    auto r = index::read_store(path);
    ASSERT_FALSE(r.ok()) << path;
    EXPECT_EQ(r.error().code, index::ErrorCode::kIo) << path;
    EXPECT_NE(r.error().message.find(path), std::string::npos) << r.error().message;
  }
  std::filesystem::remove_all(dir);
}

TEST(Store, WritesAtomicallyAndReadsBack) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("flatmpc_store_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "s.fmpc").string();
  auto w = index::write_store(path, small_build().data);
  ASSERT_TRUE(w.ok()) << w.error().message;
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1u);  // no temporary left behind
  index::StoreFileInfo info;
  auto r = index::read_store(path, &info);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(info.checksum, w.value().checksum);
  auto bad = index::write_store((dir / "missing" / "s.fmpc").string(), small_build().data);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, index::ErrorCode::kIo);
  std::filesystem::remove_all(dir);
}

// build_store (`flatmpc build`, Python's build()): a partition its
// certificate does not vouch for (here: no certificate run) is not written
// unless holes are allowed, and an old file stays as it was.
TEST(Store, BuildStoreWritesOnlyWhatTheCertificateVouchesFor) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("flatmpc_build_store_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "s.fmpc").string();
  index::Problem p = testing::paper_problem();
  p.mpc.Np = 1;
  partition::CertificateOptions none;
  none.max_rounds = 0;
  { std::ofstream(path) << "old"; }
  auto refused = partition::build_store(p, path, {}, none, false, "--allow-holes");
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("nothing written (--allow-holes writes it anyway)"),
            std::string::npos)
      << refused.error().message;
  std::ifstream old(path);
  std::string text;
  old >> text;
  EXPECT_EQ(text, "old");

  auto allowed = partition::build_store(p, path, {}, none, true, "--allow-holes");
  ASSERT_TRUE(allowed.ok()) << allowed.error().message;
  EXPECT_FALSE(allowed.value().built.certificate.certified());
  EXPECT_GT(allowed.value().built.data.regions.size(), 0u);
  index::StoreFileInfo info;
  ASSERT_TRUE(index::read_store(path, &info).ok());
  EXPECT_EQ(info.checksum, allowed.value().file.checksum);

  auto certified = partition::build_store(p, path, {}, {}, false, "--allow-holes");
  ASSERT_TRUE(certified.ok()) << certified.error().message;
  EXPECT_TRUE(certified.value().built.certificate.certified());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace flatmpc
