#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "contact_law.h"
#include "world_impl.h"

namespace dem {

void World::Impl::CollectContacts(std::vector<ContactRecord>* out) const {
  Impl copy = *this;
  Accum acc;
  copy.ForcePass(&acc, false);
  const double mu = p.contact.mu;
  const ContactLaw law(p.contact, p.dt);
  for (std::size_t k = 0; k < copy.pairs.size(); ++k) {
    const std::uint32_t i = copy.pairs.i[k], j = copy.pairs.j[k];
    const double dx = copy.body[i].x - copy.body[j].x + copy.pairs.image_x[k] * p.lx;
    const double dy = copy.body[i].y - copy.body[j].y + copy.pairs.image_y[k] * p.ly;
    const double sr = copy.body[i].rad + copy.body[j].rad;
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r >= sr) continue;
    const double nx = dx / r, ny = dy / r;
    const double dvx = copy.body[i].vx - copy.body[j].vx, dvy = copy.body[i].vy - copy.body[j].vy;
    const double fn = law.Normal(sr - r, dvx * nx + dvy * ny);
    double ft = 0;
    if (mu > 0) {
      const double ct = dvy * nx - dvx * ny -
                        (copy.body[i].rad * copy.body[i].om + copy.body[j].rad * copy.body[j].om);
      ft = law.ReportedTangential(fn, ct, copy.pairs.delta_t[k]);
    }
    out->push_back({copy.id[i], copy.id[j], nx, ny, fn, ft});
  }
  if (!has_walls()) return;
  const auto n_grains = static_cast<std::uint32_t>(n());
  for (int s = 0; s < 2; ++s) {
    const WallState& w = copy.wall[s];
    for (std::size_t ci = 0; ci < copy.wall_cand[s].size(); ++ci) {
      const std::uint32_t i = copy.wall_cand[s][ci];
      const double u = copy.body[i].x - w.x, dy = copy.body[i].y - w.y;
      const auto q = static_cast<std::int64_t>(std::floor(u / wall_spacing()));
      for (std::int64_t kd = q - 1; kd <= q + 1; ++kd) {
        const double dx = u - (static_cast<double>(kd) + 0.5) * wall_spacing();
        const double sr = copy.body[i].rad + wall_radius();
        const double r = std::sqrt(dx * dx + dy * dy);
        if (r >= sr) continue;
        const double nx = dx / r, ny = dy / r;
        const double dvx = copy.body[i].vx - w.vx, dvy = copy.body[i].vy - w.vy;
        const double fn = law.Normal(sr - r, dvx * nx + dvy * ny);
        const auto nw = static_cast<std::int64_t>(p.wall_disks);
        const auto disk = static_cast<std::uint32_t>(((kd % nw) + nw) % nw);
        double ft = 0;
        if (mu > 0) {
          double ht = 0;
          for (int m = 0; m < kWallSlots; ++m) {
            if (copy.wall_disk[s][ci * kWallSlots + m] == disk) {
              ht = copy.wall_hist[s][ci * kWallSlots + m];
            }
          }
          const double ct = dvy * nx - dvx * ny - copy.body[i].rad * copy.body[i].om;
          ft = law.ReportedTangential(fn, ct, ht);
        }
        out->push_back({copy.id[i], n_grains + static_cast<std::uint32_t>(s * p.wall_disks) + disk,
                        nx, ny, fn, ft});
      }
    }
  }
}

std::vector<ContactRecord> World::Contacts() const {
  std::vector<ContactRecord> out;
  impl_->CollectContacts(&out);
  return out;
}

std::vector<SpringRecord> World::Springs() const {
  const Impl& m = *impl_;
  std::vector<SpringRecord> out;
  for (std::size_t k = 0; k < m.pairs.size(); ++k) {
    if (m.pairs.delta_t[k] == 0.0) continue;
    const std::uint32_t a = m.id[m.pairs.i[k]], b = m.id[m.pairs.j[k]];
    out.push_back({std::min(a, b), std::max(a, b), m.pairs.delta_t[k]});
  }
  const auto n_grains = static_cast<std::uint32_t>(m.n());
  for (int s = 0; s < 2; ++s) {
    for (std::size_t c = 0; c < m.wall_cand[s].size(); ++c) {
      for (int q = 0; q < kWallSlots; ++q) {
        const std::size_t k = c * kWallSlots + q;
        if (m.wall_disk[s][k] == kNoDisk || m.wall_hist[s][k] == 0.0) continue;
        out.push_back(
            {m.id[m.wall_cand[s][c]],
             n_grains + static_cast<std::uint32_t>(s * m.p.wall_disks) + m.wall_disk[s][k],
             m.wall_hist[s][k]});
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const SpringRecord& a, const SpringRecord& b) {
    return a.i != b.i ? a.i < b.i : a.j < b.j;
  });
  return out;
}

std::vector<GrainLoad> World::Loads() const {
  Impl copy = *impl_;
  Accum acc;
  copy.ForcePass(&acc, false);
  std::vector<GrainLoad> out(copy.body.size());
  for (int k = 0; k < copy.n(); ++k) {
    out[copy.id[k]] = {copy.load[k].fx, copy.load[k].fy, copy.load[k].tq};
  }
  return out;
}

base::Status World::PlaceGrain(std::uint32_t pid, const Particle& q) {
  Impl& m = *impl_;
  if (pid >= static_cast<std::uint32_t>(m.n()))
    return base::Status::InvalidArgument("grain " + std::to_string(pid) + " does not exist");
  if (!(std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.vx) && std::isfinite(q.vy) &&
        std::isfinite(q.omega)))
    return base::Status::InvalidArgument("grain " + std::to_string(pid) + ": a non-finite state");
  Impl::Body& b = m.body[m.slot_of_id[pid]];
  b.x = q.x;
  b.y = q.y;
  b.vx = q.vx;
  b.vy = q.vy;
  b.om = q.omega;
  m.needs_rebuild = true;
  return base::Status::Ok();
}

base::Status World::SetSpring(std::uint32_t i, std::uint32_t j, double delta_t) {
  Impl& m = *impl_;
  const auto n = static_cast<std::uint32_t>(m.n());
  const std::string which = "contact (" + std::to_string(i) + ", " + std::to_string(j) + ")";
  if (!std::isfinite(delta_t))
    return base::Status::InvalidArgument(which + ": a non-finite spring");
  if (i >= n || i == j) return base::Status::InvalidArgument(which + " names no grain i");
  if (m.needs_rebuild) m.Rebuild();
  if (j < n) {
    for (std::size_t k = 0; k < m.pairs.size(); ++k) {
      const std::uint32_t a = m.id[m.pairs.i[k]], b = m.id[m.pairs.j[k]];
      if ((a == i && b == j) || (a == j && b == i)) {
        m.pairs.delta_t[k] = delta_t;
        return base::Status::Ok();
      }
    }
    return base::Status::NotFound(which + " is not within the neighbour reach");
  }
  const std::uint32_t nw = static_cast<std::uint32_t>(std::max(m.p.wall_disks, 0));
  if (!m.has_walls() || j >= n + 2 * nw)
    return base::Status::InvalidArgument(which + " names no wall disk");
  const int side = j - n >= nw ? 1 : 0;
  const std::uint32_t disk = (j - n) % nw;
  const std::uint32_t slot = m.slot_of_id[i];
  const std::vector<std::uint32_t>& cand = m.wall_cand[side];
  for (std::size_t c = 0; c < cand.size(); ++c) {
    if (cand[c] != slot) continue;
    int free = -1;
    for (int q = kWallSlots - 1; q >= 0; --q) {
      const std::size_t k = c * kWallSlots + q;
      if (m.wall_disk[side][k] == disk) {
        m.wall_hist[side][k] = delta_t;
        return base::Status::Ok();
      }
      if (m.wall_disk[side][k] == kNoDisk) free = q;
    }
    if (free < 0) return base::Status::ResourceExhausted(which + ": no free wall history slot");
    m.wall_disk[side][c * kWallSlots + free] = disk;
    m.wall_hist[side][c * kWallSlots + free] = delta_t;
    return base::Status::Ok();
  }
  return base::Status::NotFound(which + " is not within the wall's reach");
}

void World::SetWall(int side, const WallState& state) {
  impl_->wall[side] = state;
  impl_->needs_rebuild = true;
}

Particle World::WallDisk(int side, int k) const {
  const Impl& m = *impl_;
  const WallState& w = m.wall[side];
  Particle out;
  out.x = w.x + (k + 0.5) * m.wall_spacing();
  out.y = w.y;
  out.vx = w.vx;
  out.vy = w.vy;
  out.radius = m.wall_radius();
  out.mass = m.p.wall_mass;
  return out;
}

base::Status World::CheckHealth(double max_speed) const {
  const Impl& m = *impl_;
  const double max2 = max_speed * max_speed;
  for (int k = 0; k < m.n(); ++k) {
    const Impl::Body& b = m.body[k];
    const double v2 = b.vx * b.vx + b.vy * b.vy;
    auto who = [&] { return "particle " + std::to_string(m.id[k]); };
    if (!std::isfinite(b.x) || !std::isfinite(b.y) || !std::isfinite(v2) || !std::isfinite(b.om)) {
      return base::Status::Internal(who() + " has a non-finite state at step " +
                                    std::to_string(m.step));
    }
    if (v2 > max2) {
      return base::Status::Internal(who() + " moves at " + std::to_string(std::sqrt(v2)) + " > " +
                                    std::to_string(max_speed) + " (blow-up) at step " +
                                    std::to_string(m.step));
    }
    // The rim speed |omega| r enters a contact's slip velocity c_t exactly as v does, so it gets
    // the same bound. It catches the collective spin mode of crystalline clusters at too large
    // a dt (DESIGN.md, integrator), which grows while the centres barely move.
    const double rim = std::abs(b.om) * b.rad;
    if (rim > max_speed) {
      return base::Status::Internal(who() + " spins at |omega| r = " + std::to_string(rim) + " > " +
                                    std::to_string(max_speed) +
                                    " (spin instability: dt too large?) at step " +
                                    std::to_string(m.step));
    }
  }
  for (int s = 0; s < 2; ++s) {
    if (!std::isfinite(m.wall[s].y) || !std::isfinite(m.wall[s].vy)) {
      return base::Status::Internal("wall has a non-finite state at step " +
                                    std::to_string(m.step));
    }
  }
  if (m.has_walls()) {
    for (int k = 0; k < m.n(); ++k) {
      if (m.body[k].y < m.wall[0].y || m.body[k].y > m.wall[1].y) {
        return base::Status::Internal("particle " + std::to_string(m.id[k]) +
                                      " escaped through a wall at step " + std::to_string(m.step));
      }
    }
  }
  return base::Status::Ok();
}

}  // namespace dem
