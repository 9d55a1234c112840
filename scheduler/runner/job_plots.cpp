#include "runner/job_plots.h"

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "hdf5_file.h"

namespace gs {
namespace {

using nlohmann::json;

base::Result<dem::h5::File> OpenJobFile(const std::string& path) {
  auto file = dem::h5::File::Open(path);
  if (!file.ok()) return file.status();
  return file;
}

std::string SnapshotGroup(int index) {
  return "/snapshots/" + std::to_string(index);
}

}  // namespace

base::Result<json> ReadJobLoop(const std::string& job_h5) {
  auto opened = OpenJobFile(job_h5);
  if (!opened.ok()) return opened.status();
  const dem::h5::File& f = *opened;
  auto spc = f.ReadAttributeInt("/", "samples_per_cycle");
  auto discard = f.ReadAttributeInt("/", "cycles_discard");
  auto average = f.ReadAttributeInt("/", "cycles_average");
  auto gamma0 = f.ReadAttributeDouble("/", "gamma0_eff");
  auto gamma = f.ReadDataset("/series/gamma");
  auto sigma = f.ReadDataset("/series/sigma_xy");
  for (const base::Status& s : {spc.status(), discard.status(), average.status(), gamma0.status(),
                                gamma.status(), sigma.status()}) {
    if (!s.ok()) return base::Status::Corruption(job_h5 + ": " + s.message());
  }
  const std::int64_t s = *spc;
  if (s <= 0 || *discard < 0 || *average < 0 || gamma->size() != sigma->size()) {
    return base::Status::Corruption(job_h5 + ": the series do not match samples_per_cycle");
  }
  const std::size_t first = static_cast<std::size_t>(*discard * s);
  json cycles = json::array();
  std::vector<double> mean_gamma(static_cast<std::size_t>(s), 0.0);
  std::vector<double> mean_sigma(static_cast<std::size_t>(s), 0.0);
  int counted = 0;
  for (std::int64_t c = 0; c < *average; ++c) {
    const std::size_t b = first + static_cast<std::size_t>(c * s);
    if (b + static_cast<std::size_t>(s) > gamma->size()) break;
    double bar = 0;
    for (std::int64_t k = 0; k < s; ++k) bar += (*sigma)[b + static_cast<std::size_t>(k)];
    bar /= static_cast<double>(s);
    std::vector<double> g(static_cast<std::size_t>(s)), st(static_cast<std::size_t>(s));
    for (std::size_t k = 0; k < g.size(); ++k) {
      g[k] = (*gamma)[b + k];
      st[k] = (*sigma)[b + k] - bar;
      mean_gamma[k] += g[k];
      mean_sigma[k] += st[k];
    }
    cycles.push_back({{"gamma", g}, {"sigma_tilde", st}});
    ++counted;
  }
  if (counted == 0) return base::Status::Corruption(job_h5 + ": no averaged cycle in /series");
  for (std::size_t k = 0; k < mean_gamma.size(); ++k) {
    mean_gamma[k] /= counted;
    mean_sigma[k] /= counted;
  }
  json out = {{"gamma0_eff", *gamma0},
              {"samples_per_cycle", s},
              {"cycles_discard", *discard},
              {"cycles", cycles},
              {"mean_cycle", {{"gamma", mean_gamma}, {"sigma_tilde", mean_sigma}}}};
  for (const char* key : {"storage_modulus", "loss_modulus"}) {
    auto per = f.ReadDataset(std::string("/moduli/per_cycle/") + key);
    auto mean = f.ReadAttributeDouble("/moduli", key);
    auto err = f.ReadAttributeDouble("/moduli", std::string(key) + "_err");
    if (!per.ok() || !mean.ok() || !err.ok()) {
      return base::Status::Corruption(job_h5 + ": /moduli lacks " + key);
    }
    out["per_cycle"][key] = *per;
    out[key] = *mean;
    out[std::string(key) + "_err"] = *err;
  }
  int snapshots = 0;
  while (f.Exists(SnapshotGroup(snapshots) + "/x")) ++snapshots;
  out["snapshots"] = snapshots;
  return out;
}

base::Result<int> CountJobSnapshots(const std::string& job_h5) {
  auto opened = OpenJobFile(job_h5);
  if (!opened.ok()) return opened.status();
  int n = 0;
  while (opened->Exists(SnapshotGroup(n) + "/x")) ++n;
  return n;
}

base::Result<json> ReadJobSnapshot(const std::string& job_h5, int index) {
  auto count = CountJobSnapshots(job_h5);
  if (!count.ok()) return count.status();
  if (index < 0 || index >= *count) {
    return base::Status::NotFound("job.h5 has " + std::to_string(*count) +
                                  " snapshots; there is no snapshot " + std::to_string(index));
  }
  auto opened = OpenJobFile(job_h5);
  if (!opened.ok()) return opened.status();
  const dem::h5::File& f = *opened;
  const std::string g = SnapshotGroup(index);
  auto n = f.ReadAttributeInt("/", "N");
  auto box = f.ReadAttributeDouble("/", "box_length");
  auto phase = f.ReadAttributeDouble(g, "phase");
  auto x = f.ReadDataset(g + "/x");
  auto y = f.ReadDataset(g + "/y");
  auto d = f.ReadDataset(g + "/diameter");
  auto ij = f.ReadDatasetInt(g + "/contact_ij");
  // An empty snapshot stores a 0 x 4 matrix; ReadDataset flattens it.
  auto rows = f.ReadDataset(g + "/contact_nx_ny_fn_ft");
  for (const base::Status& s : {n.status(), box.status(), phase.status(), x.status(), y.status(),
                                d.status(), ij.status(), rows.status()}) {
    if (!s.ok()) return base::Status::Corruption(job_h5 + ": " + s.message());
  }
  const std::size_t grains = x->size();
  const std::size_t contacts = ij->size() / 2;
  if (y->size() != grains || d->size() != grains || static_cast<std::int64_t>(grains) != *n ||
      ij->size() % 2 != 0 || rows->size() != 4 * contacts || *box <= 0) {
    return base::Status::Corruption(job_h5 + ": " + g + " has inconsistent sizes");
  }
  std::vector<double> x1, y1, x2, y2, fn;
  std::vector<int> wall;
  double fn_max = 0;
  for (std::size_t c = 0; c < contacts; ++c) {
    const std::int64_t i = (*ij)[2 * c], j = (*ij)[2 * c + 1];
    if (i < 0 || static_cast<std::size_t>(i) >= grains || j < 0) {
      return base::Status::Corruption(job_h5 + ": " + g + " names grain " + std::to_string(i));
    }
    const std::size_t a = static_cast<std::size_t>(i);
    const double nx = (*rows)[4 * c], ny = (*rows)[4 * c + 1], f_n = (*rows)[4 * c + 2];
    double ex = 0, ey = 0;
    if (static_cast<std::size_t>(j) < grains) {
      const std::size_t b = static_cast<std::size_t>(j);
      double dx = (*x)[b] - (*x)[a];
      dx -= *box * std::round(dx / *box);
      ex = (*x)[a] + dx;
      ey = (*y)[b];
    } else {
      // n_ij = (r_i − r_j)/|r_i − r_j|: the wall disk (diameter d₀ = 1) lies against −n.
      const double reach = 0.5 * (*d)[a] + 0.5;
      ex = (*x)[a] - nx * reach;
      ey = (*y)[a] - ny * reach;
    }
    x1.push_back((*x)[a]);
    y1.push_back((*y)[a]);
    x2.push_back(ex);
    y2.push_back(ey);
    fn.push_back(f_n);
    wall.push_back(static_cast<std::size_t>(j) < grains ? 0 : 1);
    fn_max = std::max(fn_max, std::abs(f_n));
  }
  return json{
      {"index", index},
      {"count", *count},
      {"phase", *phase},
      {"N", *n},
      {"box_length", *box},
      {"grains", {{"x", *x}, {"y", *y}, {"diameter", *d}}},
      {"contacts", {{"x1", x1}, {"y1", y1}, {"x2", x2}, {"y2", y2}, {"fn", fn}, {"wall", wall}}},
      {"fn_max", fn_max}};
}

}  // namespace gs
