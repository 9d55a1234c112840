// ReadModuliCsvText on hostile tables: every failure is an InvalidArgument whose message is
// short, printable and valid UTF-8, whatever bytes the table holds.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "fit/fit.h"

namespace gs::fit {
namespace {

using namespace std::string_literals;

const std::string kHeader = "pressure_hat,gamma0_eff,storage_modulus,loss_modulus";

std::string ErrorOf(const std::string& text) {
  const auto r = ReadModuliCsvText(text, "t.csv");
  EXPECT_FALSE(r.ok()) << text.substr(0, 200);
  if (r.ok()) return "";
  EXPECT_EQ(r.status().code(), base::StatusCode::kInvalidArgument);
  const std::string& message = r.status().message();
  EXPECT_NO_THROW((void)nlohmann::json(message).dump()) << "not UTF-8: " << message;
  EXPECT_LE(message.size(), 400u) << message;
  return message;
}

bool Has(const std::string& message, const std::string& part) {
  return message.find(part) != std::string::npos;
}

TEST(CsvHostile, AHugeCellIsCutInTheMessage) {
  const std::string message =
      ErrorOf(kHeader + "\n1e-3,1e-4," + std::string(1 << 20, '7') + "x,1\n");
  EXPECT_TRUE(Has(message, "line 2, column 3 (storage_modulus): '7777")) << message;
  EXPECT_TRUE(Has(message, "…")) << message;
}

TEST(CsvHostile, NulBytesAndInvalidUtf8InTheHeaderAreEscaped) {
  const std::string message = ErrorOf(kHeader + ",co\0l\xff"s + std::string(5000, 'z') + "\n");
  EXPECT_TRUE(Has(message, "column 5 (co\\u0000l\xEF\xBF\xBDzzz")) << message;
  EXPECT_TRUE(Has(message, "unknown column")) << message;
}

TEST(CsvHostile, NulBytesInACellAreEscaped) {
  const std::string message = ErrorOf(kHeader + "\n1e-3,1e-4,0.3\0,0.01\n"s);
  EXPECT_TRUE(Has(message, "'0.3\\u0000' is not a number")) << message;
}

TEST(CsvHostile, NumbersBeyondADoubleAreNamed) {
  EXPECT_TRUE(Has(ErrorOf(kHeader + "\n1e-3,1e-4,1e999,0.01\n"),
                  "column 3 (storage_modulus): '1e999' is beyond the range of a double"));
  EXPECT_TRUE(Has(ErrorOf(kHeader + "\n-1e999,1e-4,0.3,0.01\n"), "beyond the range"));
}

TEST(CsvHostile, NanAndInfinityAreNotCoordinates) {
  EXPECT_TRUE(Has(ErrorOf(kHeader + "\nnan,1e-4,0.3,0.01\n"), "(pressure_hat): must be finite"));
  EXPECT_TRUE(Has(ErrorOf(kHeader + "\n1e-3,inf,0.3,0.01\n"), "(gamma0_eff): must be finite"));
  // A modulus may be nan (not measured): the fit leaves such points out and says why.
  const auto r = ReadModuliCsvText(kHeader + "\n1e-3,1e-4,nan,0.01\n", "t.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(std::isnan((*r)[0].storage_modulus));
}

TEST(CsvHostile, MissingColumnsAndCellsAreNamed) {
  EXPECT_TRUE(Has(ErrorOf("pressure_hat\n1e-3\n"), "missing required column 'gamma0_eff'"));
  EXPECT_TRUE(Has(ErrorOf(",,,\n"), "line 1, column 1 (): unknown column"));
  EXPECT_TRUE(Has(ErrorOf(kHeader + "\n1e-3," + std::string(100'000, ',') + "\n"),
                  "line 2: 100002 cells, the header has 4 columns"));
  EXPECT_TRUE(Has(ErrorOf("# only a comment\n\n"), "no header line"));
  EXPECT_TRUE(Has(ErrorOf(kHeader), "no data rows"));
}

TEST(CsvHostile, JobIdsMustBePrintableUtf8) {
  const std::string header = kHeader + ",job_id\n1e-3,1e-4,0.3,0.01,";
  EXPECT_TRUE(Has(ErrorOf(header + "j\xff\n"), "(job_id): 'j\xEF\xBF\xBD' is not UTF-8 text"));
  EXPECT_TRUE(Has(ErrorOf(header + "j\x01\n"), "is not UTF-8 text without control characters"));
  EXPECT_TRUE(Has(ErrorOf(header + std::string(201, 'j') + "\n"), "longer than 200 bytes"));
  const auto r = ReadModuliCsvText(header +
                                       "j\xc3\xb6"
                                       "b \"quoted\"\n",
                                   "t.csv");
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ((*r)[0].job_id,
            "j\xc3\xb6"
            "b \"quoted\"");
}

TEST(CsvHostile, LinesAreCountedWithoutATrailingNewline) {
  std::string text = kHeader + "\r\n";
  for (int i = 0; i < 1000; ++i) text += "1e-3,1e-4,0.3,0.01\r\n";
  text += "1e-3,1e-4,0.3,x";
  EXPECT_TRUE(Has(ErrorOf(text), "t.csv: line 1002, column 4 (loss_modulus): 'x' is not a number"));
}

TEST(CsvExport, AStateColumnMakesATableAnExportWhoseOtherColumnsAndUnfinishedRowsAreSkipped) {
  const std::string table =
      "job_id,key,state,pressure_hat,gamma0_eff,gamma0_over_pressure,storage_modulus,"
      "storage_modulus_err,loss_modulus,loss_modulus_err,phi_mean\n"
      "3,ab,done,1e-3,1e-4,0.1,0.3,0.01,0.02,,0.84\n"
      "4,cd,pending,1e-3,2e-4,0.2,,,,,\n"
      "5,ef,done,1e-3,4e-4,0.4,,,,,\n"  // done, but its moduli were withheld
      "6,gh,done,2e-3,4e-4,0.2,0.25,0.01,0.03,0.001,0.85\n";
  const auto r = ReadModuliCsvText(table, "export.csv");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].job_id, "3");
  EXPECT_DOUBLE_EQ((*r)[0].storage_modulus_err, 0.01);
  EXPECT_DOUBLE_EQ((*r)[0].loss_modulus_err, 0.05 * 0.02);  // an empty error cell: assumed
  EXPECT_EQ((*r)[1].job_id, "6");
  EXPECT_TRUE(Has(ErrorOf("state,pressure_hat,gamma0_eff,storage_modulus,loss_modulus\n"
                          "running,1e-3,1e-4,,\n"),
                  "no done job with moduli in this export"));
  // Without a state column an unknown column is still a misspelt name.
  EXPECT_TRUE(Has(ErrorOf(kHeader + ",phi_mean\n1e-3,1e-4,0.3,0.02,0.84\n"), "unknown column"));
}

}  // namespace
}  // namespace gs::fit
