#include "dem/lammps_data.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace dem {
namespace {

std::vector<std::string_view> Words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t k = 0;
  while (k < line.size()) {
    while (k < line.size() && (line[k] == ' ' || line[k] == '\t' || line[k] == '\r')) ++k;
    std::size_t e = k;
    while (e < line.size() && line[e] != ' ' && line[e] != '\t' && line[e] != '\r') ++e;
    if (e > k) out.push_back(line.substr(k, e - k));
    k = e;
  }
  return out;
}

bool Number(std::string_view w, double* v) {
  const auto r = std::from_chars(w.data(), w.data() + w.size(), *v);
  return r.ec == std::errc() && r.ptr == w.data() + w.size() && std::isfinite(*v);
}

bool Integer(std::string_view w, std::int64_t* v) {
  const auto r = std::from_chars(w.data(), w.data() + w.size(), *v);
  return r.ec == std::errc() && r.ptr == w.data() + w.size();
}

void AppendNumber(std::string& out, double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  out += buf;
}

}  // namespace

double LammpsAtom::mass() const {
  const double r = 0.5 * diameter;
  return 4.0 * std::numbers::pi / 3.0 * r * r * r * density;
}

base::Result<LammpsData> ParseLammpsData(std::string_view text) {
  LammpsData d;
  std::vector<std::string_view> lines;
  for (std::size_t k = 0; k <= text.size();) {
    std::size_t e = text.find('\n', k);
    if (e == std::string_view::npos) e = text.size();
    lines.push_back(text.substr(k, e - k));
    k = e + 1;
  }
  if (lines.empty()) return base::Status::InvalidArgument("LAMMPS data: empty");
  d.title = std::string(lines[0]);
  auto bad = [](std::size_t line, const std::string& why) {
    return base::Status::InvalidArgument("LAMMPS data line " + std::to_string(line + 1) + ": " +
                                         why);
  };
  std::int64_t n_atoms = -1;
  enum class Section { kHeader, kAtoms, kVelocities } section = Section::kHeader;
  std::vector<LammpsAtom> atoms;
  std::vector<std::vector<double>> velocities;
  for (std::size_t k = 1; k < lines.size(); ++k) {
    std::string_view line = lines[k];
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) {
      line = line.substr(0, hash);
    }
    const auto w = Words(line);
    if (w.empty()) continue;
    if (w[0] == "Atoms") {
      section = Section::kAtoms;
      continue;
    }
    if (w[0] == "Velocities") {
      section = Section::kVelocities;
      continue;
    }
    if (section == Section::kHeader) {
      std::int64_t count = 0;
      double lo = 0, hi = 0;
      if (w.size() == 2 && w[1] == "atoms" && Integer(w[0], &count) && count >= 0) {
        n_atoms = count;
      } else if (w.size() == 3 && w[1] == "atom" && w[2] == "types" && Integer(w[0], &count)) {
        d.atom_types = static_cast<int>(count);
      } else if (w.size() == 4 && Number(w[0], &lo) && Number(w[1], &hi) && w[2] == "xlo") {
        d.xlo = lo;
        d.xhi = hi;
      } else if (w.size() == 4 && Number(w[0], &lo) && Number(w[1], &hi) && w[2] == "ylo") {
        d.ylo = lo;
        d.yhi = hi;
      } else if (w.size() == 4 && w[2] == "zlo") {
        // 2d: z is ignored
      } else {
        return bad(k, "not a header this reader knows: '" + std::string(line.substr(0, 80)) + "'");
      }
      continue;
    }
    if (!std::isdigit(static_cast<unsigned char>(w[0][0]))) {
      return bad(k, "section '" + std::string(w[0]) + "' is not Atoms or Velocities");
    }
    if (section == Section::kAtoms) {
      if (w.size() != 7 && w.size() != 10) {
        return bad(k, "an atom needs id type diameter density x y z [ix iy iz]");
      }
      LammpsAtom a;
      std::int64_t type = 0;
      double z = 0;
      if (!Integer(w[0], &a.id) || !Integer(w[1], &type) || !Number(w[2], &a.diameter) ||
          !Number(w[3], &a.density) || !Number(w[4], &a.x) || !Number(w[5], &a.y) ||
          !Number(w[6], &z)) {
        return bad(k, "a field of the atom is not a number");
      }
      if (!(a.diameter > 0) || !(a.density > 0) || type < 1) {
        return bad(k, "diameter and density must be > 0 and type >= 1");
      }
      a.type = static_cast<int>(type);
      atoms.push_back(a);
    } else {
      if (w.size() != 7) return bad(k, "a velocity needs id vx vy vz wx wy wz");
      std::vector<double> v(7);
      std::int64_t id = 0;
      if (!Integer(w[0], &id)) return bad(k, "the id is not an integer");
      v[0] = static_cast<double>(id);
      for (int q = 1; q < 7; ++q) {
        if (!Number(w[q], &v[q])) return bad(k, "a velocity is not a number");
      }
      velocities.push_back(std::move(v));
    }
  }
  if (n_atoms < 0) return base::Status::InvalidArgument("LAMMPS data: no 'N atoms' header");
  if (static_cast<std::int64_t>(atoms.size()) != n_atoms) {
    return base::Status::InvalidArgument("LAMMPS data: " + std::to_string(n_atoms) +
                                         " atoms declared, " + std::to_string(atoms.size()) +
                                         " listed");
  }
  std::sort(atoms.begin(), atoms.end(),
            [](const LammpsAtom& a, const LammpsAtom& b) { return a.id < b.id; });
  for (std::size_t k = 1; k < atoms.size(); ++k) {
    if (atoms[k].id == atoms[k - 1].id) {
      return base::Status::InvalidArgument("LAMMPS data: atom " + std::to_string(atoms[k].id) +
                                           " listed twice");
    }
  }
  for (const auto& v : velocities) {
    const auto id = static_cast<std::int64_t>(v[0]);
    auto it = std::lower_bound(atoms.begin(), atoms.end(), id,
                               [](const LammpsAtom& a, std::int64_t i) { return a.id < i; });
    if (it == atoms.end() || it->id != id) {
      return base::Status::InvalidArgument("LAMMPS data: a velocity for unknown atom " +
                                           std::to_string(id));
    }
    it->vx = v[1];
    it->vy = v[2];
    it->omega = v[6];
  }
  d.atoms = std::move(atoms);
  return d;
}

std::string FormatLammpsData(const LammpsData& d) {
  std::string out = d.title + "\n\n" + std::to_string(d.atoms.size()) + " atoms\n" +
                    std::to_string(d.atom_types) + " atom types\n\n";
  auto bounds = [&](double lo, double hi, const char* name) {
    AppendNumber(out, lo);
    out += ' ';
    AppendNumber(out, hi);
    out += name;
  };
  bounds(d.xlo, d.xhi, " xlo xhi\n");
  bounds(d.ylo, d.yhi, " ylo yhi\n");
  out += "-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n";
  for (const LammpsAtom& a : d.atoms) {
    out += std::to_string(a.id) + ' ' + std::to_string(a.type);
    for (double v : {a.diameter, a.density, a.x, a.y}) {
      out += ' ';
      AppendNumber(out, v);
    }
    out += " 0\n";
  }
  out += "\nVelocities\n\n";
  for (const LammpsAtom& a : d.atoms) {
    out += std::to_string(a.id);
    for (double v : {a.vx, a.vy}) {
      out += ' ';
      AppendNumber(out, v);
    }
    out += " 0 0 0 ";
    AppendNumber(out, a.omega);
    out += '\n';
  }
  return out;
}

LammpsData LammpsDataOfWorld(const World& world, std::string title) {
  const WorldParams& p = world.params();
  LammpsData d;
  d.title = std::move(title);
  auto density_for = [](double diameter, double mass) {
    const double r = 0.5 * diameter;
    return mass / (4.0 * std::numbers::pi / 3.0 * r * r * r);
  };
  double ylo = 0, yhi = 0;
  const auto grains = world.ParticlesById();
  for (std::size_t k = 0; k < grains.size(); ++k) {
    const Particle& g = grains[k];
    LammpsAtom a;
    a.id = static_cast<std::int64_t>(k + 1);
    a.type = 1;
    a.diameter = 2 * g.radius;
    a.density = density_for(a.diameter, g.mass);
    a.x = p.periodic_x ? g.x - p.lx * std::floor(g.x / p.lx) : g.x;
    a.y = g.y;
    a.vx = g.vx;
    a.vy = g.vy;
    a.omega = g.omega;
    ylo = k == 0 ? g.y - g.radius : std::min(ylo, g.y - g.radius);
    yhi = k == 0 ? g.y + g.radius : std::max(yhi, g.y + g.radius);
    d.atoms.push_back(a);
  }
  if (p.walls != WallMode::kNone) {
    for (int side = 0; side < 2; ++side) {
      for (int k = 0; k < p.wall_disks; ++k) {
        const Particle disk = world.WallDisk(side, k);
        LammpsAtom a;
        a.id = static_cast<std::int64_t>(d.atoms.size() + 1);
        a.type = 2 + side;
        a.diameter = p.wall_diameter;
        a.density = density_for(p.wall_diameter, p.wall_mass / p.wall_disks);
        a.x = disk.x - p.lx * std::floor(disk.x / p.lx);
        a.y = disk.y;
        a.vx = disk.vx;
        a.vy = disk.vy;
        d.atoms.push_back(a);
      }
    }
    ylo = world.wall(0).y - p.wall_diameter;
    yhi = world.wall(1).y + p.wall_diameter;
  } else if (p.periodic_y) {
    ylo = 0;
    yhi = p.ly;
  }
  d.xlo = 0;
  d.xhi = p.periodic_x ? p.lx : 0;
  if (!p.periodic_x) {
    for (const LammpsAtom& a : d.atoms) {
      d.xlo = std::min(d.xlo, a.x - a.diameter);
      d.xhi = std::max(d.xhi, a.x + a.diameter);
    }
  }
  d.ylo = ylo;
  d.yhi = yhi;
  return d;
}

std::vector<Particle> GrainsOfLammpsData(const LammpsData& data) {
  std::vector<Particle> out;
  for (const LammpsAtom& a : data.atoms) {
    if (a.type != 1) continue;
    Particle q;
    q.x = a.x;
    q.y = a.y;
    q.vx = a.vx;
    q.vy = a.vy;
    q.omega = a.omega;
    q.radius = 0.5 * a.diameter;
    q.mass = a.mass();
    q.inertia = q.mass * a.diameter * a.diameter / 8;
    out.push_back(q);
  }
  return out;
}

}  // namespace dem
