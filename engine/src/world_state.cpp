#include <cmath>
#include <initializer_list>
#include <string>
#include <type_traits>
#include <utility>

#include "base/bytes.h"
#include "state_image.h"
#include "world_impl.h"

namespace dem {

// --- persistence (the world image of dem/state_format.h) ------------------------------------

namespace {

// A new field in one of these structs: add it to VisitFields below (or to Save and Load), describe
// it in dem/state_format.h and bump kStateFormatVersion.
static_assert(sizeof(ContactParams) == 6 * 8);
static_assert(sizeof(WorldParams) == 120);
static_assert(sizeof(WallState) == 4 * 8);
static_assert(sizeof(Drive) == 32);

constexpr std::uint64_t kMaxGrains = std::uint64_t{1} << 30;
constexpr std::uint64_t kMaxPairs = 64 * kMaxGrains;
constexpr std::size_t kGrainBytes = 4 + 8 * 8;
constexpr std::size_t kReferenceBytes = 2 * 8;
constexpr std::size_t kPairBytes = 4 + 4 + 1 + 1 + 8;
constexpr std::size_t kCandidateBytes = 4 + kWallSlots * (4 + 8);

// The fields of PARM in their order; P is WorldParams or const WorldParams.
template <class P, class F>
void VisitFields(P& p, F&& f) {
  static_assert(std::is_same_v<std::remove_const_t<P>, WorldParams>);
  f(p.contact.kn, p.contact.eta_n, p.contact.kt, p.contact.eta_t, p.contact.mu, p.dt, p.skin, p.lx,
    p.ly, p.periodic_x, p.periodic_y, base::Enum8(p.walls, 2, "wall mode"), p.wall_disks,
    p.wall_diameter, p.wall_mass, p.wall_damping, p.pressure,
    base::Enum8(p.contact.lever_arm, 1, "lever arm"));
}

void PutParams(base::ByteWriter& w, const WorldParams& p) {
  VisitFields(p, base::FieldWriter(w));
}

void GetParams(base::ByteReader& r, WorldParams* p) {
  VisitFields(*p, base::FieldReader(r));
  if (r.ok()) {
    if (base::Status s = CheckParams(*p); !s.ok()) r.Fail(s.message());
  }
}

bool Finite(std::initializer_list<double> values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

}  // namespace

std::string World::Save() const {
  const Impl& m = *impl_;
  // A new member of Impl: if it is state (not scratch), write it below, read it in Load,
  // describe it in dem/state_format.h and bump kStateFormatVersion.
  static_assert(sizeof(Impl::Body) == 6 * 8);
  static_assert(sizeof(Impl) == 1144);
  const std::size_t n = m.body.size();
  state::ImageWriter image(state::Kind::kWorld);
  image.Section("PARM", [&](base::ByteWriter& w) { PutParams(w, m.p); });
  image.Section("GRNS", [&](base::ByteWriter& w) {
    w.PutU64(n);
    for (std::size_t k = 0; k < n; ++k) {
      const Impl::Body& b = m.body[k];
      w.PutU32(m.id[k]);
      for (double v : {b.x, b.y, b.vx, b.vy, b.om, b.rad, m.mass[k], m.inertia[k]}) w.PutF64(v);
    }
  });
  image.Section("NBRS", [&](base::ByteWriter& w) {
    w.PutBool(m.needs_rebuild);
    w.PutI64(m.rebuilds);
    w.PutU64(m.x_ref.size());
    for (std::size_t k = 0; k < m.x_ref.size(); ++k) {
      w.PutF64(m.x_ref[k]);
      w.PutF64(m.y_ref[k]);
    }
    w.PutU64(m.pairs.size());
    for (std::size_t k = 0; k < m.pairs.size(); ++k) {
      w.PutU32(m.pairs.i[k]);
      w.PutU32(m.pairs.j[k]);
      w.PutU8(static_cast<std::uint8_t>(m.pairs.image_x[k]));
      w.PutU8(static_cast<std::uint8_t>(m.pairs.image_y[k]));
      w.PutF64(m.pairs.delta_t[k]);
    }
  });
  image.Section("WALL", [&](base::ByteWriter& w) {
    w.PutU32(kWallSlots);
    for (int s = 0; s < 2; ++s) {
      for (double v : {m.wall[s].y, m.wall[s].vy, m.wall[s].x, m.wall[s].vx, m.wall_y_ref[s]}) {
        w.PutF64(v);
      }
      w.PutU64(m.wall_cand[s].size());
      for (std::size_t c = 0; c < m.wall_cand[s].size(); ++c) {
        w.PutU32(m.wall_cand[s][c]);
        for (int q = 0; q < kWallSlots; ++q) {
          w.PutU32(m.wall_disk[s][c * kWallSlots + q]);
          w.PutF64(m.wall_hist[s][c * kWallSlots + q]);
        }
      }
    }
  });
  image.Section("CLCK", [&](base::ByteWriter& w) {
    w.PutBool(m.drive.on);
    w.PutF64(m.drive.amplitude);
    w.PutF64(m.drive.omega);
    w.PutI64(m.drive.start_step);
    w.PutI64(m.step);
    w.PutF64(m.time);
    w.PutF64(m.grain_area);
  });
  return std::move(image).Finish();
}

base::Result<World> World::Load(std::string_view bytes) {
  auto image = state::ImageReader::Open(bytes, state::Kind::kWorld);
  if (!image.ok()) return image.status();
  World w;
  Impl& m = *w.impl_;
  std::size_t n = 0;
  image->Section("PARM", [&](base::ByteReader& r) { GetParams(r, &m.p); });
  image->Section("GRNS", [&](base::ByteReader& r) {
    std::uint64_t count = 0;
    if (!r.GetCount(&count, kMaxGrains, kGrainBytes, "grains")) return;
    if (count == 0) {
      r.Fail("no grains");
      return;
    }
    n = count;
    m.body.resize(n);
    m.id.resize(n);
    m.mass.resize(n);
    m.inertia.resize(n);
    m.slot_of_id.assign(n, kNoDisk);
    for (std::size_t k = 0; k < n && r.ok(); ++k) {
      Impl::Body& b = m.body[k];
      r.GetU32(&m.id[k]);
      for (double* v : {&b.x, &b.y, &b.vx, &b.vy, &b.om, &b.rad, &m.mass[k], &m.inertia[k]}) {
        r.GetF64(v);
      }
      if (!r.ok()) return;
      const std::string which = "grain in slot " + std::to_string(k);
      if (m.id[k] >= n || m.slot_of_id[m.id[k]] != kNoDisk) {
        r.Fail(which + " has id " + std::to_string(m.id[k]) +
               ", not a unique id below the grain count " + std::to_string(n));
        return;
      }
      m.slot_of_id[m.id[k]] = static_cast<std::uint32_t>(k);
      if (!Finite({b.x, b.y, b.vx, b.vy, b.om}) || !(std::isfinite(b.rad) && b.rad > 0) ||
          !(std::isfinite(m.mass[k]) && m.mass[k] > 0) ||
          !(std::isfinite(m.inertia[k]) && m.inertia[k] > 0)) {
        r.Fail(which + ": a non-finite state or a radius, mass or inertia <= 0");
        return;
      }
    }
  });
  image->Section("NBRS", [&](base::ByteReader& r) {
    r.GetBool(&m.needs_rebuild);
    r.GetI64(&m.rebuilds);
    std::uint64_t count = 0;
    if (!r.GetCount(&count, n, kReferenceBytes, "reference positions")) return;
    if (count != 0 && count != n) {
      r.Fail(std::to_string(count) + " reference positions for " + std::to_string(n) + " grains");
      return;
    }
    if (count == 0 && !m.needs_rebuild) {
      r.Fail("no reference positions, yet no neighbour rebuild pending");
      return;
    }
    m.x_ref.resize(count);
    m.y_ref.resize(count);
    for (std::size_t k = 0; k < count; ++k) {
      r.GetF64(&m.x_ref[k]);
      r.GetF64(&m.y_ref[k]);
    }
    if (!r.GetCount(&count, kMaxPairs, kPairBytes, "pairs")) return;
    m.pairs.i.resize(count);
    m.pairs.j.resize(count);
    m.pairs.image_x.resize(count);
    m.pairs.image_y.resize(count);
    m.pairs.delta_t.resize(count);
    for (std::size_t k = 0; k < count && r.ok(); ++k) {
      std::uint8_t ix = 0, iy = 0;
      r.GetU32(&m.pairs.i[k]);
      r.GetU32(&m.pairs.j[k]);
      r.GetU8(&ix);
      r.GetU8(&iy);
      r.GetF64(&m.pairs.delta_t[k]);
      m.pairs.image_x[k] = static_cast<std::int8_t>(ix);
      m.pairs.image_y[k] = static_cast<std::int8_t>(iy);
      if (r.ok() && (m.pairs.i[k] >= n || m.pairs.j[k] >= n || m.pairs.i[k] == m.pairs.j[k] ||
                     !std::isfinite(m.pairs.delta_t[k]))) {
        r.Fail("pair " + std::to_string(k) + " (" + std::to_string(m.pairs.i[k]) + ", " +
               std::to_string(m.pairs.j[k]) + ") is not two distinct slots below " +
               std::to_string(n) + " with a finite spring");
      }
    }
  });
  image->Section("WALL", [&](base::ByteReader& r) {
    std::uint32_t slots = 0;
    if (r.GetU32(&slots) && slots != kWallSlots) {
      r.Fail(std::to_string(slots) + " history slots per wall candidate, this engine has " +
             std::to_string(kWallSlots));
    }
    for (int s = 0; s < 2 && r.ok(); ++s) {
      for (double* v :
           {&m.wall[s].y, &m.wall[s].vy, &m.wall[s].x, &m.wall[s].vx, &m.wall_y_ref[s]}) {
        r.GetF64(v);
      }
      if (r.ok() &&
          !Finite({m.wall[s].y, m.wall[s].vy, m.wall[s].x, m.wall[s].vx, m.wall_y_ref[s]})) {
        r.Fail("wall " + std::to_string(s) + " has a non-finite state");
      }
      std::uint64_t count = 0;
      if (!r.GetCount(&count, n, kCandidateBytes, "wall candidates")) return;
      m.wall_cand[s].resize(count);
      m.wall_disk[s].resize(count * kWallSlots);
      m.wall_hist[s].resize(count * kWallSlots);
      for (std::size_t c = 0; c < count && r.ok(); ++c) {
        r.GetU32(&m.wall_cand[s][c]);
        if (r.ok() && m.wall_cand[s][c] >= n) {
          r.Fail("wall candidate " + std::to_string(c) + " is slot " +
                 std::to_string(m.wall_cand[s][c]) + " >= " + std::to_string(n));
        }
        for (int q = 0; q < kWallSlots; ++q) {
          std::uint32_t& disk = m.wall_disk[s][c * kWallSlots + q];
          double& hist = m.wall_hist[s][c * kWallSlots + q];
          r.GetU32(&disk);
          r.GetF64(&hist);
          if (r.ok() && ((disk != kNoDisk && static_cast<std::int64_t>(disk) >= m.p.wall_disks) ||
                         !std::isfinite(hist))) {
            r.Fail("wall candidate " + std::to_string(c) + " has disk " + std::to_string(disk) +
                   " or a non-finite spring");
          }
        }
      }
    }
    if (r.ok() && m.p.walls != WallMode::kNone && !(m.wall[1].y > m.wall[0].y)) {
      r.Fail("the top wall is not above the bottom wall");
    }
  });
  image->Section("CLCK", [&](base::ByteReader& r) {
    r.GetBool(&m.drive.on);
    r.GetF64(&m.drive.amplitude);
    r.GetF64(&m.drive.omega);
    r.GetI64(&m.drive.start_step);
    r.GetI64(&m.step);
    r.GetF64(&m.time);
    r.GetF64(&m.grain_area);
    if (r.ok() && !Finite({m.drive.amplitude, m.drive.omega, m.time, m.grain_area})) {
      r.Fail("a non-finite drive, time or grain area");
    }
  });
  GS_RETURN_IF_ERROR(image->Finish());
  m.inv_mass.resize(n);
  m.inv_inertia.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    m.inv_mass[k] = 1.0 / m.mass[k];
    m.inv_inertia[k] = 1.0 / m.inertia[k];
  }
  m.load.assign(n, Impl::Load{0, 0, 0, 0});
  return w;
}

base::Status World::Restore(std::string_view bytes) {
  auto loaded = Load(bytes);
  if (!loaded.ok()) return loaded.status();
  *this = std::move(*loaded);
  return base::Status::Ok();
}

}  // namespace dem
