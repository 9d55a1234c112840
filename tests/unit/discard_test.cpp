// service/discard.h: what cycles_discard "auto" chose, per result and over a campaign.
#include "service/discard.h"

#include <gtest/gtest.h>

namespace gs::service {
namespace {

using nlohmann::json;

json AutoResult(int n, bool steady) {
  return {{"cycles_discarded", n},
          {"steady_state", {{"t_storage", 0.5}, {"t_loss", -1.0}, {"steady", steady}}}};
}

TEST(Discard, OfAResultAndOfAnOlderResultWithoutIt) {
  const json d = DiscardOfResult(AutoResult(6, true));
  EXPECT_EQ(d["cycles_discarded"], 6);
  EXPECT_EQ(d["steady_state"]["t_loss"], -1.0);
  const json old = DiscardOfResult({{"storage_modulus", 0.3}});
  EXPECT_TRUE(old["cycles_discarded"].is_null());
  EXPECT_TRUE(old["steady_state"].is_null());
  EXPECT_TRUE(DiscardOfResult("not an object")["cycles_discarded"].is_null());
}

TEST(Discard, SummaryCountsAutoJobsAndThoseAtTheirMaximum) {
  const json s = DiscardSummary(
      {AutoResult(4, true), AutoResult(10, false), AutoResult(7, true), {{"cycles_discarded", 2}}});
  EXPECT_EQ(s["jobs"], 4);
  EXPECT_EQ(s["auto_jobs"], 3);
  EXPECT_EQ(s["min"], 4);
  EXPECT_EQ(s["max"], 10);
  EXPECT_EQ(s["total"], 21);
  EXPECT_DOUBLE_EQ(s["mean"].get<double>(), 7.0);
  EXPECT_EQ(s["at_max"], 1);
  EXPECT_EQ(FormatDiscardSummary(s),
            "cycles discarded (auto): 4..10, mean 7.0, 21 in all over 3 jobs; 1 not steady at "
            "their maximum");
  EXPECT_EQ(FormatDiscardSummary(DiscardSummary({{{"cycles_discarded", 2}}})), "");
}

}  // namespace
}  // namespace gs::service
