// flatmpc_embedded_workload: the queries the firmware runs and the library's
// answers to them (scripts/embedded.sh).
//   --store S --out DIR [--seed N]
// writes DIR/workload.bin (the queries, 32 bytes each: float x[6], float
// psi, int32 hint, little-endian; the firmware reads it through
// semihosting, so its size is not bound by the board's flash),
// DIR/workload.h (its path and size, and longest.bin's), DIR/longest.bin
// (the adversarial classes' states with the region each belongs to, 32
// bytes each: int32 region, float x[6], float psi) and DIR/expected.txt (one line a
// query: class status region v1 v2 v3 thrust roll pitch exempt, exempt 1
// when the state lies within the float export's resolution of a boundary,
// where SPEC section 2's tolerance lets the status go either way: a step of
// kBoundaryStep along an axis changes its status, or its region is thinner
// than kFloatResolution). Classes: uniform
// in X; constrained (states whose region has at least three active
// constraint rows); near the bounds of X (one coordinate within 1e-3 of its
// bound); closed-loop trajectories, each query hinted with the previous
// step's region; and the adversarial classes of issue 26, no hint:
// per_region (the Chebyshev centre of every region) and facet (per region
// one point just inside a facet, the facets taken in turn).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <random>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/parameter.hpp"
#include "flatmpc/index/problem.hpp"
#include "flatmpc/index/region_points.hpp"

namespace {

using flatmpc::index::Control;
using flatmpc::index::ExplicitMpc;
using flatmpc::index::StateVector;

struct Query {
  const char* kind;
  StateVector x;
  double psi;
  int hint;
  bool thin = false;  // in a region thinner than float resolves (Chebyshev radius < 1e-6)
  int region = -1;    // the adversarial classes: the region whose centre or facet point x is
};

// The queries of the four classes, from one seed.
std::vector<Query> sample_queries(const ExplicitMpc& mpc, unsigned seed, int uniform,
                                  int constrained, int near_bounds, int trajectories, int steps) {
  Eigen::VectorXd lo, hi;
  mpc.problem().mpc.X.axis_bounds(&lo, &hi);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0), yaw(-3.1, 3.1);
  auto in_box = [&](double shrink) {
    StateVector x;
    for (int i = 0; i < 6; ++i) x(i) = shrink * (lo(i) + (hi(i) - lo(i)) * unit(rng));
    return x;
  };
  std::vector<Query> q;
  for (int i = 0; i < uniform; ++i) q.push_back({"uniform", in_box(1.0), yaw(rng), -1});
  for (int tries = 0, n = 0; n < constrained && tries < 1000000; ++tries) {
    const StateVector x = in_box(1.0);
    const int r = mpc.locate_first_hit(x);
    if (r < 0 || mpc.regions()[r].active.size() < 3) continue;
    q.push_back({"constrained", x, yaw(rng), -1});
    ++n;
  }
  for (int i = 0; i < near_bounds; ++i) {
    StateVector x = in_box(1.0);
    const int axis = i % 6;
    x(axis) = (i / 6) % 2 ? hi(axis) - 1e-3 * unit(rng) : lo(axis) + 1e-3 * unit(rng);
    q.push_back({"near_bounds", x, yaw(rng), -1});
  }
  const auto A = flatmpc::index::state_matrix(mpc.problem().model);
  const auto B = flatmpc::index::input_matrix(mpc.problem().model);
  for (int t = 0; t < trajectories; ++t) {
    StateVector x = in_box(0.7);
    const double psi = yaw(rng);
    int hint = -1;
    for (int k = 0; k < steps; ++k) {
      const int r = mpc.locate_first_hit(x);
      if (r < 0) break;
      q.push_back({"trajectory", x, psi, hint});
      Control c;
      mpc.control_in(r, x, psi, &c);
      x = A * x + B * c.v;
      hint = r;
    }
  }

  return q;
}

constexpr double kBoundaryStep = 1e-6;
constexpr double kFloatResolution = 1e-6;

static_assert(std::endian::native == std::endian::little,
              "workload.bin is read as little-endian by the Cortex-M4");

// One interior point of every region and one point just inside one of its
// facets (at most max_regions regions, evenly spread over the ids).
void adversarial_queries(const ExplicitMpc& mpc, int max_regions, std::vector<Query>* q) {
  const std::vector<flatmpc::index::InteriorPoint> centres = flatmpc::index::region_centres(mpc);
  const long long n = static_cast<long long>(centres.size());
  const long long take = std::min<long long>(n, max_regions);
  std::vector<Query> facets;
  for (long long k = 0; k < take; ++k) {
    const int id = static_cast<int>(k * n / take);
    const StateVector& c = centres[static_cast<std::size_t>(id)].x;
    // A centre the LP was unsure of (radius < 0) is held to the allowance.
    const double radius = centres[static_cast<std::size_t>(id)].radius;
    const bool thin = radius >= 0 && radius < kFloatResolution;
    q->push_back({"per_region", c, 0.1 * (id % 61) - 3.0, -1, thin, id});
    const std::vector<StateVector> f = flatmpc::index::facet_points(mpc, id, c);
    if (!f.empty())
      facets.push_back({"facet", f[static_cast<std::size_t>(id) % f.size()], 0.0, -1, thin, id});
  }
  q->insert(q->end(), facets.begin(), facets.end());
}

// Writes out/workload.h, workload.bin, longest.bin and expected.txt (the
// header comment's formats) for the queries q of store; false when a file
// could not be written.
bool write_workload(const ExplicitMpc& mpc, const std::string& store, const std::string& out,
                    const std::vector<Query>& q) {
  const std::string bin = out + "/workload.bin", paths = out + "/longest.bin";
  std::ofstream h(out + "/workload.h"), e(out + "/expected.txt"), b(bin, std::ios::binary),
      l(paths, std::ios::binary);
  const auto named =
      std::count_if(q.begin(), q.end(), [](const Query& s) { return s.region >= 0; });
  h << "/* Generated by flatmpc_embedded_workload from " << store << "; do not edit. */\n"
    << "#include <stdint.h>\n#define FMPC_WORKLOAD_SIZE " << q.size() << "u\n"
    << "#define FMPC_WORKLOAD_FILE \"" << bin << "\"\n"
    << "typedef struct { float x[6]; float psi; int32_t hint; } fmpc_query;\n"
    << "/* The adversarial classes' states with their regions, for the build with\n"
    << "   step marks to run each region's steps on their longest paths. */\n"
    << "#define FMPC_LONGEST_SIZE " << named << "u\n"
    << "#define FMPC_LONGEST_FILE \"" << paths << "\"\n"
    << "typedef struct { int32_t region; float x[6]; float psi; } fmpc_region_state;\n";
  e.precision(17);
  const auto grid = flatmpc::index::make_locator("grid", mpc);
  for (const Query& s : q) {
    float rec[7];
    for (int i = 0; i < 6; ++i) rec[i] = static_cast<float>(s.x(i));
    rec[6] = static_cast<float>(s.psi);
    const std::int32_t hint = s.hint;
    b.write(reinterpret_cast<const char*>(rec), sizeof rec);
    b.write(reinterpret_cast<const char*>(&hint), sizeof hint);
    if (s.region >= 0) {
      const std::int32_t region = s.region;
      l.write(reinterpret_cast<const char*>(&region), sizeof region);
      l.write(reinterpret_cast<const char*>(rec), sizeof rec);
    }
    // The library answers the state the firmware sees (rounded to float).
    const StateVector xf = flatmpc::index::rounded_to_float(s.x);
    const double psif = flatmpc::index::rounded_to_float(s.psi);
    const int r = mpc.locate_first_hit(xf);
    e << s.kind << ' ' << (r >= 0 ? 0 : 1) << ' ' << r;
    Control c;
    if (r >= 0) mpc.control_in(r, xf, psif, &c);
    e << ' ' << c.v(0) << ' ' << c.v(1) << ' ' << c.v(2) << ' ' << c.u.thrust << ' ' << c.u.roll
      << ' ' << c.u.pitch << ' '
      << (s.thin || flatmpc::index::near_feasible_boundary(*grid, xf, r >= 0, kBoundaryStep) ? 1
                                                                                             : 0)
      << '\n';
  }
  h.close(), e.close(), b.close(), l.close();
  return h && e && b && l;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Write the embedded workload and the library's answers"};
  std::string store, out;
  unsigned seed = 7;
  int uniform = 600, constrained = 500, near_bounds = 400, trajectories = 20, steps = 40;
  int per_region = 1 << 30;
  app.add_option("--store", store, "Region store")->required();
  app.add_option("--out", out, "Output folder (must exist)")
      ->required()
      ->check(CLI::ExistingDirectory);
  app.add_option("--seed", seed, "Random seed")->capture_default_str();
  // A count of states of one class: at least 0.
  auto count = [&app](const char* name, int& n, const char* what) {
    return app.add_option(name, n, what)->check(CLI::Range(0, 1 << 30));
  };
  count("--uniform", uniform, "States drawn uniformly in X")->capture_default_str();
  count("--constrained", constrained,
        "States whose region has at least three active constraint rows")
      ->capture_default_str();
  count("--near-bounds", near_bounds, "States with one coordinate within 1e-3 of X's bound")
      ->capture_default_str();
  count("--trajectories", trajectories,
        "Closed-loop trajectories of 40 steps, each query hinted with the step before")
      ->capture_default_str();
  count("--per-region", per_region,
        "Regions whose centre and one facet point are queried (default: all)");
  CLI11_PARSE(app, argc, argv);

  auto loaded = ExplicitMpc::load(store);
  if (!loaded) {
    std::fprintf(stderr, "flatmpc_embedded_workload: %s\n", loaded.error().message.c_str());
    return 1;
  }
  const ExplicitMpc& mpc = loaded.value();
  std::vector<Query> q =
      sample_queries(mpc, seed, uniform, constrained, near_bounds, trajectories, steps);
  if (per_region > 0) adversarial_queries(mpc, per_region, &q);
  if (!write_workload(mpc, store, out, q)) {
    std::fprintf(stderr, "flatmpc_embedded_workload: could not write the workload in %s\n",
                 out.c_str());
    return 1;
  }
  std::printf(
      "%zu queries (%d uniform, %d constrained, %d near the bounds, trajectories, and per region "
      "its centre and a facet point)\n",
      q.size(), uniform, constrained, near_bounds);
  return 0;
}
