// LAMMPS data files (atom_style sphere, 2d) as a way in and out of the engine: a packing made
// here continues in LAMMPS (`read_data`), and a LAMMPS state starts a world here.
//
// Layout written and read: a title line; "N atoms", "T atom types", "xlo xhi", "ylo yhi",
// "zlo zhi" headers; an "Atoms # sphere" section (id type diameter density x y z [ix iy iz]) and
// an optional "Velocities" section (id vx vy vz wx wy wz). Type 1 is a grain; types 2 and 3 are
// the disks of the bottom and top wall rows. LAMMPS's read_data turns a density into the mass
// 4/3 pi r^3 density even in 2d, so that is the density written for a mass m (m = d^2 here).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "dem/world.h"

namespace dem {

struct LammpsAtom {
  std::int64_t id = 0;
  int type = 1;
  double diameter = 1, density = 1;
  double x = 0, y = 0, vx = 0, vy = 0, omega = 0;
  double mass() const;  // what read_data makes of diameter and density
};

struct LammpsData {
  std::string title;
  double xlo = 0, xhi = 0, ylo = 0, yhi = 0;
  int atom_types = 3;
  std::vector<LammpsAtom> atoms;  // sorted by id
};

// Reads the layout above; any other section, a count that disagrees, or a bad number gives an
// InvalidArgument naming the line.
base::Result<LammpsData> ParseLammpsData(std::string_view text);
// Numbers as %.17g, so that ParseLammpsData(FormatLammpsData(d)) gives d back.
std::string FormatLammpsData(const LammpsData& data);

// The grains of a world (type 1, ids 1..N by grain id) and, with walls, its wall disks (types 2
// and 3); x is wrapped into [0, lx) along a periodic x. The box spans [0, lx) and, with walls,
// the wall centre lines +- one wall diameter.
LammpsData LammpsDataOfWorld(const World& world, std::string title);
// The grains (type 1) of a data file as particles, in id order, with their masses (mass()) and
// the disk inertia m d^2 / 8.
std::vector<Particle> GrainsOfLammpsData(const LammpsData& data);

}  // namespace dem
