// ReadModuliCsv: the table of `grainsweep fit TABLE.csv`.
#include <charconv>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string_view>

#include "fit/fit.h"

namespace gs::fit {
namespace {

enum class Column {
  kPressure,
  kGamma0,
  kStorage,
  kLoss,
  kMu,
  kOmega,
  kN,
  kStorageErr,
  kLossErr,
  kSeed,
  kJobId
};

const std::map<std::string, Column, std::less<>>& Columns() {
  static const std::map<std::string, Column, std::less<>> columns = {
      {"pressure_hat", Column::kPressure},
      {"gamma0_eff", Column::kGamma0},
      {"storage_modulus", Column::kStorage},
      {"loss_modulus", Column::kLoss},
      {"mu", Column::kMu},
      {"omega_hat_over_2pi", Column::kOmega},
      {"N", Column::kN},
      {"storage_modulus_err", Column::kStorageErr},
      {"loss_modulus_err", Column::kLossErr},
      {"seed", Column::kSeed},
      {"job_id", Column::kJobId}};
  return columns;
}

constexpr const char* kRequired[] = {"pressure_hat", "gamma0_eff", "storage_modulus",
                                     "loss_modulus"};

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}

std::vector<std::string_view> Split(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      cells.push_back(Trim(line.substr(start, i - start)));
      start = i + 1;
    }
  }
  return cells;
}

template <class T>
std::optional<T> Parse(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  T v{};
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

class Reader {
 public:
  Reader(std::string path, double rel) : path_(std::move(path)), rel_(rel) {}

  base::Status Header(std::string_view line, int number) {
    line_ = number;
    if (line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);  // a UTF-8 byte-order mark
    const std::vector<std::string_view> names = Split(line);
    for (std::size_t i = 0; i < names.size(); ++i) {
      const auto it = Columns().find(names[i]);
      if (it == Columns().end()) {
        return Error(i, std::string(names[i]),
                     "unknown column (known: pressure_hat, gamma0_eff, "
                     "storage_modulus, loss_modulus, mu, omega_hat_over_2pi, N, "
                     "storage_modulus_err, loss_modulus_err, seed, job_id)");
      }
      for (Column c : header_) {
        if (c == it->second) return Error(i, std::string(names[i]), "column given twice");
      }
      header_.push_back(it->second);
      names_.emplace_back(names[i]);
    }
    for (const char* r : kRequired) {
      if (!Has(Columns().at(r))) {
        return base::Status::InvalidArgument(Where() + ": missing required column '" + r + "'");
      }
    }
    return base::Status::Ok();
  }

  base::Status Row(std::string_view line, int number) {
    line_ = number;
    const std::vector<std::string_view> cells = Split(line);
    if (cells.size() != header_.size()) {
      return base::Status::InvalidArgument(Where() + ": " + std::to_string(cells.size()) +
                                           " cells, the header has " +
                                           std::to_string(header_.size()) + " columns");
    }
    ModulusPoint p;
    // A table without these columns does not say them: unknown, not the struct's defaults.
    p.mu = p.omega_hat_over_2pi = NaN;
    p.N = 0;
    for (std::size_t i = 0; i < cells.size(); ++i) GS_RETURN_IF_ERROR(Cell(i, cells[i], p));
    Assume(p.storage_modulus, p.storage_modulus_err, p);
    Assume(p.loss_modulus, p.loss_modulus_err, p);
    points_.push_back(std::move(p));
    return base::Status::Ok();
  }

  base::Result<std::vector<ModulusPoint>> Finish() {
    if (header_.empty()) return base::Status::InvalidArgument(path_ + ": no header line");
    if (points_.empty()) return base::Status::InvalidArgument(path_ + ": no data rows");
    return std::move(points_);
  }

 private:
  bool Has(Column c) const {
    for (Column h : header_) {
      if (h == c) return true;
    }
    return false;
  }

  std::string Where() const { return path_ + ": line " + std::to_string(line_); }

  base::Status Error(std::size_t column, const std::string& name, const std::string& what) const {
    return base::Status::InvalidArgument(Where() + ", column " + std::to_string(column + 1) + " (" +
                                         name + "): " + what);
  }

  // A missing error becomes the assumed relative error, recorded on the point.
  void Assume(double value, double& err, ModulusPoint& p) const {
    if (!std::isnan(err)) return;
    err = rel_ * std::abs(value);
    p.assumed_relative_error = rel_;
  }

  base::Status Number(std::size_t i, std::string_view cell, bool finite, double& out) const {
    const std::optional<double> v = Parse<double>(cell);
    if (!v) {
      std::string what = "empty cell";
      if (!cell.empty()) {  // appended piecewise: GCC 12 misreports "'" + string as overlapping
        what = "'";
        what.append(cell).append("' is not a number");
      }
      return Error(i, names_[i], what);
    }
    if (finite && !std::isfinite(*v)) return Error(i, names_[i], "must be finite");
    out = *v;
    return base::Status::Ok();
  }

  base::Status Cell(std::size_t i, std::string_view cell, ModulusPoint& p) const {
    switch (header_[i]) {
      case Column::kPressure:
        return Number(i, cell, true, p.pressure_hat);
      case Column::kGamma0:
        return Number(i, cell, true, p.gamma0_eff);
      case Column::kStorage:
        return Number(i, cell, false, p.storage_modulus);
      case Column::kLoss:
        return Number(i, cell, false, p.loss_modulus);
      case Column::kMu:
        return Number(i, cell, true, p.mu);
      case Column::kOmega:
        return Number(i, cell, true, p.omega_hat_over_2pi);
      case Column::kStorageErr:
        return cell.empty() ? base::Status::Ok() : Number(i, cell, false, p.storage_modulus_err);
      case Column::kLossErr:
        return cell.empty() ? base::Status::Ok() : Number(i, cell, false, p.loss_modulus_err);
      case Column::kN: {
        const std::optional<int> n = Parse<int>(cell);
        if (!n || *n < 0) return Error(i, names_[i], "must be a non-negative integer");
        p.N = *n;
        return base::Status::Ok();
      }
      case Column::kSeed: {
        const std::optional<std::uint64_t> s = Parse<std::uint64_t>(cell);
        if (!s) return Error(i, names_[i], "must be a non-negative integer");
        p.seed = *s;
        return base::Status::Ok();
      }
      case Column::kJobId:
        p.job_id = std::string(cell);
        return base::Status::Ok();
    }
    return base::Status::Internal("unhandled column");
  }

  std::string path_;
  double rel_;
  int line_ = 0;
  std::vector<Column> header_;
  std::vector<std::string> names_;
  std::vector<ModulusPoint> points_;
};

}  // namespace

base::Result<std::vector<ModulusPoint>> ReadModuliCsv(const std::string& path,
                                                      double default_relative_error) {
  if (!(std::isfinite(default_relative_error) && default_relative_error > 0)) {
    return base::Status::InvalidArgument("default relative error must be a positive number");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return base::Status::NotFound(path + ": no such file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return base::Status::IOError(path + ": cannot be opened");
  Reader reader(path, default_relative_error);
  std::string line;
  bool header = false;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::string_view body = Trim(line);
    if (body.empty() || body.front() == '#') continue;
    if (!header) {
      GS_RETURN_IF_ERROR(reader.Header(line, number));
      header = true;
    } else {
      GS_RETURN_IF_ERROR(reader.Row(line, number));
    }
  }
  if (in.bad()) return base::Status::IOError(path + ": read error");
  return reader.Finish();
}

}  // namespace gs::fit
