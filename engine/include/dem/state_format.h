// The state image format: how World, Preparation and Shear save their whole state
// (World::Save, Preparation::Save, Shear::Save) so that a load continues bit-identically.
//
// The scheduler stores these images inside its own framed files (checkpoint, checkpoint.prev,
// DATA/prepared/<key>.state); this header describes the image only.
//
// Coding (base/bytes.h): every number little-endian whatever the host, fixed width.
//   u8 u32 u64   unsigned;  i32 i64  two's complement;  f64  IEEE-754 binary64 bits as a u64
//   bool         u8, 0 or 1 (anything else is refused)
//   vec<T>       u64 count, then count elements of type T
// Nothing is ever copied from memory as a struct.
//
// Image
// -----
//   magic        8 bytes   "GS-STATE"
//   format       u32       kStateFormatVersion of the writer
//   kind         u32       1 world, 2 preparation, 3 shear
//   engine_len   u32       1..64
//   engine       engine_len bytes, ASCII: dem::EngineVersion() of the writer
//   body_length  u64       bytes of the sections that follow
//   body         the kind's sections, in the order given below
//   crc          u32       CRC-32 (base::Crc32, the IEEE polynomial) of every byte before it
// These first five fields keep their place and meaning in every format version, so that any
// reader can name the version and the engine of an image it refuses ("world state written by
// engine grainsweep-dem-1 in format 1; this engine (grainsweep-dem-2) reads format 2").
//
// Section: tag (4 ASCII bytes), length (u64), then exactly `length` bytes of payload. The
// reader wants each section of its kind in order, and refuses a missing or unexpected tag, a
// payload it does not consume to the last byte, and bytes after the last section or after the
// CRC. Lengths and counts are checked against the bytes present before anything is allocated.
//
// World image (kind 1). Reduced units m0 = kn = d0 = 1; slots are the current memory order of
// the grains (re-sorted at every neighbour rebuild), ids their stable numbers.
//   PARM  world parameters (WorldParams), 112 bytes
//           f64 kn, eta_n, kt, eta_t, mu          contact law
//           f64 dt                                time step
//           f64 skin                              Verlet skin, d0
//           f64 lx, ly                            box lengths (period along a periodic axis)
//           bool periodic_x, periodic_y
//           u8 walls                              0 none, 1 fixed, 2 under pressure
//           i32 wall_disks                        disks per wall
//           f64 wall_diameter, wall_mass          per wall
//           f64 wall_damping                      xi_d
//           f64 pressure                          P
//           u8 lever_arm                          0 radius, 1 contact point (format 3)
//         refused unless World::Create would accept it.
//   GRNS  grains: u64 n (1..2^30), then per slot, 68 bytes:
//           u32 id                                0..n-1, each once
//           f64 x, y, vx, vy, omega               finite
//           f64 radius, mass, inertia             finite, > 0
//         1/mass and 1/inertia are recomputed on load (IEEE division: the bits they had).
//   NBRS  Verlet list
//           bool needs_rebuild                    a rebuild is due before the next force pass
//           i64 rebuilds                          rebuilds so far
//           u64 m, then m x {f64 x_ref, y_ref}    positions at the last rebuild, by slot;
//                                                 m = n, or 0 while no rebuild was done
//           u64 p, then p x 18 bytes:             the pairs
//             u32 i, j                            slots, distinct, < n
//             i8 image_x, image_y                 r_ij = r_i - r_j + image * (lx, ly)
//             f64 delta_t                         tangential spring, 0 if none
//   WALL  walls
//           u32 slots                             history slots per candidate: 3
//           then for side 0 (bottom) and 1 (top):
//             f64 y, vy                           centre line and its velocity
//             f64 x, vx                           drive offset of the row and its velocity
//             f64 y_ref                           y at the last rebuild
//             u64 c, then c x 40 bytes:           grains near the wall
//               u32 slot
//               3 x {u32 disk, f64 delta_t}       touched wall disk (0xffffffff: none), spring
//   CLCK  drive and clock
//           bool on; f64 amplitude, omega; i64 start_step     the x drive (Drive)
//           i64 step; f64 time                    steps done, time
//           f64 grain_area                        sum of pi r^2
//
// Preparation image (kind 2)
//   JOB_  the job (JobParams), 161 bytes
//           i32 N; u64 seed; f64 mu, pressure_hat, gamma0_eff, omega_hat_over_2pi
//           f64 phi_ini, growth_increment, growth_vn_tol; i64 growth_relax_cap
//           f64 compress_vn_rel_tol; i64 compress_window; f64 compress_wall_speed_tol
//           i64 compress_step_cap; f64 mu_growth, mu_compression, dt
//           i32 cycles_discard, cycles_average, samples_per_cycle; f64 dt
//           i32 angular_bins, snapshots
//           u8 lever_arm (format 3)
//           only with cycles_discard "auto" (ShearParams::steady.on): i32 min, max
//   PREP  u8 stage (0 growth, 1 compression, 2 done); f64 box length L0
//         i32 increments_total, increments_done
//         i64 relax_steps, growth_steps, compression_steps, window_steps
//         f64 last_window_vn (-1 before the first window); bool radii_set
//   WRLD  a whole world image, as above (its own header and CRC); its N must be the job's.
//
// Shear image (kind 3)
//   JOB_  as in the preparation image
//   SHR_  f64 L0; i32 steps_per_cycle, stride (steps_per_cycle = stride * samples_per_cycle)
//         i64 start_step (world step at which the shear began), done (shear steps done)
//         i32 angular samples taken at strain zero, at strain maximum
//         only with cycles_discard "auto": i32 cycles discarded (-1 while still discarding);
//         bool steady; f64 t_storage, t_loss (the last steady-state test, dem/steady_state.h)
//   SMPL  u64 k, then k x 14 f64: t, gamma, sigma_xy, sigma_xx, sigma_yy, R, Ly, phi, z, Vn,
//         Pw_top, Pw_bottom, wall_shear_top, wall_shear_bottom (ShearSample)
//   ANGL  4 x vec<f64> of angular_bins sums: zeta_n, zeta_t at strain zero, then at maximum
//         4 x vec<f64>: per cycle b, c at strain zero, then b, c at maximum
//   SNAP  u64 s (<= 64), then per snapshot: f64 phase; vec<f64> x, y, diameter (by id);
//         u64 c, then c x {u32 i, j; f64 nx, ny, f_n, f_t} (ContactRecord)
//   WRLD  a whole world image; its N must be the job's.
//
// The two "only with" tails are optional: a section that ends before them is a job with a
// fixed cycles_discard, so those jobs' images are unchanged; a reader older than the tails
// refuses an image that has them (trailing bytes) and the work is redone.
//
// Changing the format: a field added, removed, reordered, retyped or given another meaning
// bumps kStateFormatVersion, updates this description and the serialiser (world.cpp,
// protocol.cpp: static_asserts on the structs' sizes sit there to catch a new member). Images of
// another version are refused, never converted: the runner then redoes the work they held.
// Format 1 (before this header) was raw struct copies under the magics GSWORLD2, GSPREP01 and
// GSSHEAR1; such images are refused as format 1.
#pragma once

#include <cstdint>

namespace dem {

inline constexpr char kStateMagic[9] = "GS-STATE";  // 8 bytes in the image, no terminator
inline constexpr std::uint32_t kStateFormatVersion = 3;

}  // namespace dem
