// Point location: which critical region holds a state. Every locator gives
// the answer of the paper's sequential search: a region holding x exactly
// (on a shared facet, where two regions hold x, either: their laws agree
// there), else the least violated one within the boundary tolerance, else -1
// (ExplicitMpc::locate_first_hit is the reference of the tests).
//
// Thread-safety: locators are immutable after construction; locate() is
// const and safe for concurrent readers. A locator refers to the
// ExplicitMpc it was built from, which must outlive it.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"

namespace flatmpc::index {

struct LocateStats {
  long long candidates = 0;  // regions tested exactly
  int walk_steps = 0;        // facets crossed (walk)
  bool fell_back = false;    // the walk handed over to its cold locator
};

class Locator {
 public:
  virtual ~Locator() = default;
  virtual std::string name() const = 0;
  // hint: a region id to start from (-1: none); "walk" and "grid" use it.
  // Precondition: x is finite (index::evaluate() checks it).
  virtual int locate(const StateVector& x, int hint = -1, LocateStats* stats = nullptr) const = 0;
  // Bytes of the locator's own index (not the regions).
  virtual std::size_t memory_bytes() const = 0;
};

// Locates x with the locator and answers with the region's law
// (ExplicitMpc::control_in), or, where no region holds x,
// ExplicitMpc::evaluate_outside (strict: outside; nearest: a law evaluated
// where it is valid, clipped into S_v); kInvalidInput when x or psi is not
// finite.
EvalStatus evaluate(const ExplicitMpc& mpc, const Locator& locator, const StateVector& x,
                    double psi, LookupMode mode, Control* out, int hint = -1,
                    Detail detail = Detail::kFirstMove);

// The region holding a point just beyond facet i of r (the facet's point
// nearest to toward, by default r's box centre, moved 1e-6 out along its
// normal), found by point_query; -1 when none (the facet bounds the feasible
// set or X). Walks use it where the builder's move rule names no region
// across.
int region_beyond_facet(const Region& r, int i, const Locator& point_query);
int region_beyond_facet(const Region& r, int i, const Locator& point_query,
                        const StateVector& toward);

// The default cold locator: the fastest one that is correct.
inline constexpr const char* kDefaultLocator = "grid";

// Names accepted by make_locator(): "linear" (the paper's sequential search:
// every region tested, the least cost among those holding x; the baseline of
// TAB. 1), "first_hit" (the same scan stopping at the first region holding
// x), "rtree", "walk", "grid", "tree". "sequential" is accepted as another
// name for "linear".
std::vector<std::string> locator_names();
// True for every name make_locator() accepts (the above and "sequential").
bool is_locator_name(const std::string& name);
// nullptr for an unknown name.
std::unique_ptr<Locator> make_locator(const std::string& name, const ExplicitMpc& mpc);

}  // namespace flatmpc::index
