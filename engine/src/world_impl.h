// What the files of World share: its state (World::Impl) and the helpers of that state. The
// files: world.cpp (the step: rebuild, forces, walls, integration, whose kernel is pair_kernel.h;
// the accessors and controls), world_access.cpp (reports, health and the validation surface),
// world_state.cpp (Save and Load).
#pragma once

#include <cstdint>
#include <vector>

#include "base/status.h"
#include "dem/world.h"
#include "neighbor_list.h"
#include "pair_kernel.h"

namespace dem {

constexpr int kWallSlots = 3;  // a grain can touch at most 3 disks of a row spaced ~d0
constexpr std::uint32_t kNoDisk = 0xffffffffu;

struct Accum {
  double sxx = 0, sxy = 0, syy = 0, r = 0, vn = 0, vt = 0;
  std::int64_t grain_contacts = 0, wall_contacts = 0;

  // One contact's share of the stress sums: branch (dx, dy), force (fx, fy), overlap.
  void AddContact(double dx, double dy, double fx, double fy, double delta) {
    sxx += dx * fx;
    syy += dy * fy;
    sxy += dx * fy + dy * fx;
    r += dx * fy - dy * fx;
    vn += delta * delta;
  }
};

// The tangential springs of a pair list, bucketed by the smaller stable id of each pair, so
// that a rebuilt list finds its pairs' springs in O(1) each (a grain has a handful of contacts).
class SpringsById {
 public:
  void Collect(const PairList& pairs, const std::vector<std::uint32_t>& id) {
    start_.assign(id.size() + 1, 0);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (pairs.delta_t[k] != 0.0) ++start_[Low(id[pairs.i[k]], id[pairs.j[k]]) + 1];
    }
    for (std::size_t a = 0; a < id.size(); ++a) start_[a + 1] += start_[a];
    other_.resize(start_.back());
    spring_.resize(start_.back());
    fill_.assign(start_.begin(), start_.end() - 1);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (pairs.delta_t[k] == 0.0) continue;
      const std::uint32_t a = id[pairs.i[k]], b = id[pairs.j[k]];
      const std::uint32_t q = fill_[Low(a, b)]++;
      other_[q] = std::max(a, b);
      spring_[q] = pairs.delta_t[k];
    }
  }
  // The spring of the pair (a, b), 0 if it had none.
  double Find(std::uint32_t a, std::uint32_t b) const {
    const std::uint32_t lo = Low(a, b), hi = std::max(a, b);
    for (std::uint32_t q = start_[lo]; q < start_[lo + 1]; ++q) {
      if (other_[q] == hi) return spring_[q];
    }
    return 0.0;
  }
  // Empties the buckets (keeping their memory), so that copies of a world stay cheap.
  void Clear() {
    start_.clear();
    other_.clear();
    spring_.clear();
    fill_.clear();
  }

 private:
  static std::uint32_t Low(std::uint32_t a, std::uint32_t b) { return std::min(a, b); }
  std::vector<std::uint32_t> start_, other_, fill_;
  std::vector<double> spring_;
};

struct World::Impl {
  WorldParams p;
  // Particle state, slot order (re-sorted by cell at every neighbour rebuild).
  // What a contact reads of each grain and what it accumulates (pair_kernel.h); everything
  // else stays SoA.
  using Body = kernel::Body;
  using Load = kernel::Load;
  std::vector<Body> body;
  std::vector<Load> load;
  std::vector<double> inv_mass, inv_inertia, mass, inertia;
  std::vector<double> sx, sy, srad;  // scratch copies of x, y, radius for the neighbour builder
  std::vector<std::uint32_t> id;
  std::vector<std::uint32_t> slot_of_id;
  // Verlet list and the positions it was built at.
  PairList pairs;
  std::vector<double> x_ref, y_ref;
  double wall_y_ref[2] = {0, 0};
  bool needs_rebuild = true;
  // The integrator zeroes the loads as it reads them, for the next force pass.
  bool loads_zero = false;
  std::int64_t rebuilds = 0;
  // Grains near each wall, and per candidate up to kWallSlots (disk, delta_t) histories.
  std::vector<std::uint32_t> wall_cand[2];
  std::vector<std::uint32_t> wall_disk[2];
  std::vector<double> wall_hist[2];
  WallState wall[2];
  double wall_f[2][2] = {{0, 0}, {0, 0}};  // force of grains on wall side: x, y
  Drive drive;
  std::int64_t step = 0;
  double time = 0;
  double grain_area = 0;
  NeighborBuilder builder;
  SpringsById springs;
  std::vector<std::uint32_t> order_scratch;
  std::vector<double> permute_scratch;

  int n() const { return static_cast<int>(body.size()); }
  bool has_walls() const { return p.walls != WallMode::kNone; }
  double wall_spacing() const { return p.lx / p.wall_disks; }
  double wall_radius() const { return 0.5 * p.wall_diameter; }
  double box_ly() const { return has_walls() ? wall[1].y - wall[0].y : p.ly; }
  double volume() const {
    const double ly = box_ly();
    return (p.lx > 0 ? p.lx : 1.0) * (ly > 0 ? ly : 1.0);
  }
  BoxGeometry box() const { return {p.lx, p.ly, p.periodic_x, p.periodic_y}; }

  void Rebuild();
  void Permute(const std::vector<std::uint32_t>& order);
  void UpdateDriveWalls();
  template <bool kFriction, bool kObserve>
  void Forces(Accum* acc);
  template <bool kFriction, bool kObserve>
  void WallForces(int side, Accum* acc);
  bool Integrate();
  void ForcePass(Accum* acc, bool observe);
  Observables Finish(const Accum& acc) const;
  void CollectContacts(std::vector<ContactRecord>* out) const;
};

// What Create and Load both require of the parameters.
base::Status CheckParams(const WorldParams& params);

}  // namespace dem
