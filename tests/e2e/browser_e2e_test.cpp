// The status page in a real browser: a `grainsweep serve` with the fake runner, a campaign
// submitted over HTTP, and headless Chromium loading `GET /`. The assertions are on the DOM
// after the page's scripts ran (chromium --dump-dom), so they only pass if the page fetched the
// JSON API and rendered it: the campaign row, job counts and progress, the job table, and, once
// the campaign has finished, its fits. Chromium's console log is checked for uncaught errors,
// and a screenshot is taken. Skips when /usr/bin/chromium is not installed.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/process.h"
#include "common/temp_dir.h"

#ifndef GRAINSWEEP_BIN
#error "GRAINSWEEP_BIN must name the grainsweep-fake binary"
#endif
#ifndef GS_EXAMPLES_DIR
#error "GS_EXAMPLES_DIR must name the examples directory"
#endif

namespace gs::e2e {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;
using gs::testing::FreePort;
using gs::testing::Process;
using gs::testing::ReadFile;

constexpr const char* kChromium = "/usr/bin/chromium";

// A temp dir named gs-browser-e2e-XXXXXX.
struct TempDir : gs::testing::TempDir {
  TempDir() : gs::testing::TempDir("gs-browser-e2e") {}
};

// `grainsweep-fake serve` (the fake runner) on a free loopback port.
class Server {
 public:
  Server(const TempDir& dir, int workers, int fake_ms) : port_(FreePort()) {
    process_ = std::make_unique<Process>(
        std::vector<std::string>{GRAINSWEEP_BIN, "serve", "--db", dir.File("db"), "--data",
                                 dir.File("data"), "--workers", std::to_string(workers), "--port",
                                 std::to_string(port_)},
        std::vector<std::string>{"GRAINSWEEP_FAKE_RUNNER_MS=" + std::to_string(fake_ms)},
        dir.File("serve.out"), dir.File("serve.err"));
    httplib::Client c("127.0.0.1", port_);
    const auto until = Clock::now() + std::chrono::seconds(15);
    while (Clock::now() < until) {
      auto r = c.Get("/api/health");
      if (r && r->status == 200) {
        up_ = true;
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ADD_FAILURE() << "the server did not come up: " << ReadFile(dir.File("serve.err"));
  }
  bool up() const { return up_; }
  int port() const { return port_; }
  std::string Url(const std::string& path) const {
    return "http://127.0.0.1:" + std::to_string(port_) + path;
  }
  int Terminate() {
    process_->Signal(SIGTERM);
    return process_->Wait();
  }

 private:
  int port_;
  bool up_ = false;
  std::unique_ptr<Process> process_;
};

json GetJson(httplib::Client& c, const std::string& path) {
  auto r = c.Get(path);
  if (!r || r->status != 200) {
    ADD_FAILURE() << "GET " << path << " failed: " << (r ? r->body : httplib::to_string(r.error()));
    return nullptr;
  }
  return json::parse(r->body, nullptr, false);
}

// One headless Chromium run: the DOM after scripts (or a screenshot) and its console log.
struct Page {
  int status = -1;
  std::string dom;
  std::string log;
};

class Browser {
 public:
  explicit Browser(const TempDir& dir) : dir_(dir) {}

  // `mode` is "--dump-dom" or "--screenshot=FILE". A fresh profile each run: nothing cached.
  Page Run(const std::string& url, const std::string& mode) {
    const std::string n = std::to_string(++runs_);
    const std::string profile = dir_.File("profile-" + n);
    fs::create_directories(profile);
    std::vector<std::string> args = {kChromium,
                                     "--headless",
                                     "--no-sandbox",
                                     "--disable-gpu",
                                     "--disable-quic",
                                     "--no-first-run",
                                     "--disable-background-networking",
                                     "--disable-component-update",
                                     "--disable-sync",
                                     "--disable-dev-shm-usage",
                                     "--user-data-dir=" + profile,
                                     "--enable-logging=stderr",
                                     "--v=0",
                                     "--virtual-time-budget=5000",
                                     "--window-size=1200,900",
                                     mode,
                                     url};
    Page page;
    {
      Process p(args, {}, dir_.File("chromium-" + n + ".out"), dir_.File("chromium-" + n + ".err"));
      page.status = p.WaitOrKill(90);
    }
    page.dom = ReadFile(dir_.File("chromium-" + n + ".out"));
    page.log = ReadFile(dir_.File("chromium-" + n + ".err"));
    std::error_code ec;
    fs::remove_all(profile, ec);
    return page;
  }

  Page DumpDom(const std::string& url) { return Run(url, "--dump-dom"); }

  // Dumps the DOM until `ok(page)` holds, for up to `timeout_s`; returns the last page.
  Page PollDom(const std::string& url, const std::function<bool(const Page&)>& ok,
               double timeout_s = 20) {
    const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
    Page page;
    do {
      page = DumpDom(url);
      if (ok(page)) return page;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    } while (Clock::now() < until);
    return page;
  }

 private:
  const TempDir& dir_;
  int runs_ = 0;
};

bool Has(const std::string& text, const std::string& what) {
  return text.find(what) != std::string::npos;
}

// The inner HTML of the first <tbody> after `<table id="ID">`, or "" when absent.
std::string TableBody(const std::string& dom, const std::string& id) {
  const auto t = dom.find("<table id=\"" + id + "\"");
  if (t == std::string::npos) return "";
  const auto b = dom.find("<tbody>", t);
  const auto e = dom.find("</tbody>", t);
  if (b == std::string::npos || e == std::string::npos || e < b) return "";
  return dom.substr(b + 7, e - b - 7);
}

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + what.size())) ++n;
  return n;
}

// The text of the element with id `id` (no nested tags expected), or "".
std::string ElementText(const std::string& dom, const std::string& id) {
  const auto a = dom.find("id=\"" + id + "\"");
  if (a == std::string::npos) return "";
  const auto b = dom.find('>', a);
  const auto e = dom.find('<', b);
  if (b == std::string::npos || e == std::string::npos) return "";
  return dom.substr(b + 1, e - b - 1);
}

// What the page wrote to its console, as Chromium logs it with --enable-logging=stderr
// ("...:INFO:CONSOLE:12] "Uncaught TypeError: ...", source: ..."): uncaught exceptions,
// failed resource loads and console.* calls. The page logs nothing when it works.
std::string PageErrors(const Page& p) {
  std::string out;
  std::istringstream in(p.log);
  for (std::string line; std::getline(in, line);) {
    if (Has(line, ":CONSOLE") || Has(line, "Uncaught")) out += line + "\n";
  }
  return out;
}

// What a page that worked shows in every load: its own status line says it updated.
void ExpectHealthy(const Page& p, const std::string& what) {
  EXPECT_EQ(p.status, 0) << what << ": chromium exited " << p.status << "\n" << p.log;
  EXPECT_EQ(PageErrors(p), "") << what;
  const std::string status = ElementText(p.dom, "status");
  EXPECT_TRUE(status.starts_with("updated ")) << what << ": status line '" << status << "'";
}

class BrowserE2E : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kChromium)) {
      GTEST_SKIP() << kChromium << " is not installed (scripts/setup.sh installs chromium); "
                   << "the status page is not tested in a browser";
    }
  }
};

TEST_F(BrowserE2E, PageShowsCampaignProgressJobsAndFitsWithFakeRunner) {
  TempDir dir;
  Server server(dir, 2, 100);
  ASSERT_TRUE(server.up());
  httplib::Client http("127.0.0.1", server.port());
  http.set_read_timeout(30, 0);

  const std::string spec = ReadFile(std::string(GS_EXAMPLES_DIR) + "/quick.json");
  ASSERT_TRUE(Has(spec, "\"quick-mu1\"")) << "examples/quick.json changed";
  auto posted = http.Post("/api/campaigns", spec, "application/json");
  ASSERT_TRUE(posted) << httplib::to_string(posted.error());
  ASSERT_EQ(posted->status, 201) << posted->body;
  const auto id = json::parse(posted->body).value("id", 0LL);
  ASSERT_GT(id, 0);
  const std::string ids = std::to_string(id);
  const json summary = GetJson(http, "/api/campaigns/" + ids);
  ASSERT_TRUE(summary.is_object());
  const int total = summary["jobs"]["total"].get<int>();
  ASSERT_GT(total, 50) << "the job table should need more than one page";

  // The page as served holds no campaign data: whatever the browser shows below came from JS.
  auto raw = http.Get("/");
  ASSERT_TRUE(raw);
  ASSERT_EQ(raw->status, 200);
  EXPECT_TRUE(Has(raw->body, "<table id=\"campaigns\">"));
  EXPECT_FALSE(Has(raw->body, "quick-mu1"));

  Browser browser(dir);
  const std::string counts = " / " + std::to_string(total) + "</td>";

  // The overview: the campaign's row with its name, done / total, and a progress bar.
  Page home = browser.PollDom(server.Url("/"), [&](const Page& p) {
    return Has(TableBody(p.dom, "campaigns"), "quick-mu1");
  });
  ExpectHealthy(home, "overview");
  {
    const std::string rows = TableBody(home.dom, "campaigns");
    EXPECT_EQ(Count(rows, "<tr "), 1u) << rows;
    EXPECT_TRUE(Has(rows, "<td>" + ids + "</td><td>quick-mu1</td>")) << rows;
    EXPECT_TRUE(Has(rows, counts)) << rows;
    EXPECT_TRUE(Has(rows, "<div class=\"bar\"><div style=\"width:")) << rows;
    EXPECT_TRUE(Has(home.dom, "<div id=\"detail\" hidden=")) << "no campaign selected yet";
  }

  // The campaign's view (#campaign=ID): title, a full first page of jobs, and the pager.
  const std::string detail_url = server.Url("/#campaign=" + ids);
  Page detail = browser.PollDom(detail_url, [&](const Page& p) {
    return Count(TableBody(p.dom, "jobs"), "<tr class=\"click\" data-job=") > 0;
  });
  ExpectHealthy(detail, "campaign view");
  {
    EXPECT_FALSE(Has(detail.dom, "<div id=\"detail\" hidden")) << "the detail stays hidden";
    const std::string title = ElementText(detail.dom, "detail-title");
    EXPECT_TRUE(title.starts_with("Campaign " + ids + " — quick-mu1 (")) << title;
    EXPECT_TRUE(Has(title, "%)")) << title;
    const std::string jobs = TableBody(detail.dom, "jobs");
    EXPECT_EQ(Count(jobs, "<tr class=\"click\" data-job="), 50u) << jobs;
    EXPECT_TRUE(Has(jobs, "<td>shear</td>")) << jobs;
    EXPECT_EQ(ElementText(detail.dom, "page"), " 1–50 of " + std::to_string(total) + " ");
  }

  // Let it finish, then the page must show it done and show the fits the API reports.
  const auto until = Clock::now() + std::chrono::seconds(120);
  json s;
  do {
    s = GetJson(http, "/api/campaigns/" + ids);
    if (s.is_object() && s["jobs"]["pending"] == 0 && s["jobs"]["running"] == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  } while (Clock::now() < until);
  ASSERT_TRUE(s.is_object());
  ASSERT_EQ(s["jobs"]["pending"], 0) << s.dump();
  ASSERT_EQ(s["jobs"]["running"], 0) << s.dump();
  ASSERT_EQ(s["state"], "done") << s.dump();
  // The fits are refit after the last job lands: wait until none is still provisional.
  json fits;
  const auto refit_until = Clock::now() + std::chrono::seconds(30);
  const auto settled = [](const json& fs) {
    if (!fs.is_array() || fs.empty()) return false;
    for (const auto& f : fs) {
      if (f.value("status", "") == "provisional") return false;
    }
    return true;
  };
  do {
    fits = GetJson(http, "/api/campaigns/" + ids + "/fits");
    if (settled(fits)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  } while (Clock::now() < refit_until);
  ASSERT_TRUE(settled(fits)) << fits.dump();
  const std::set<std::string> known = {"final", "provisional", "cannot_fit"};

  const std::string done_counts = "<td class=\"num\">" + std::to_string(total) + counts;
  const auto shows_fits = [&](const std::string& fit_rows) {
    for (const auto& f : fits) {
      if (!Has(fit_rows, "<td>" + f.value("status", "?") + "</td>")) return false;
    }
    return Count(fit_rows, "<tr>") == fits.size();
  };
  Page finished = browser.PollDom(detail_url, [&](const Page& p) {
    return Has(TableBody(p.dom, "campaigns"), done_counts) && shows_fits(TableBody(p.dom, "fits"));
  });
  ExpectHealthy(finished, "finished campaign");
  {
    const std::string rows = TableBody(finished.dom, "campaigns");
    EXPECT_TRUE(Has(rows, "<td>done</td>")) << rows;
    EXPECT_TRUE(Has(rows, done_counts)) << rows;
    EXPECT_TRUE(Has(rows, "style=\"width:100.0%\"")) << rows;
    EXPECT_TRUE(Has(ElementText(finished.dom, "detail-title"), "(done, 100.0%)"));
    const std::string fit_rows = TableBody(finished.dom, "fits");
    EXPECT_EQ(Count(fit_rows, "<tr>"), fits.size()) << fit_rows;
    for (const auto& f : fits) {
      const std::string status = f.value("status", "");
      EXPECT_TRUE(known.contains(status)) << f.dump();
      EXPECT_TRUE(Has(fit_rows, "<td>" + status + "</td>")) << status << " not shown:\n"
                                                            << fit_rows;
    }
  }

  // A screenshot of the finished campaign's view: a real, non-trivial PNG.
  const std::string png = dir.File("page.png");
  Page shot = browser.Run(detail_url, "--screenshot=" + png);
  EXPECT_EQ(shot.status, 0) << shot.log;
  EXPECT_EQ(PageErrors(shot), "");
  const std::string image = ReadFile(png);
  ASSERT_GT(image.size(), 2000u) << shot.log;
  EXPECT_EQ(image.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  if (const char* keep = std::getenv("GS_BROWSER_E2E_SCREENSHOT")) {
    std::ofstream(keep, std::ios::binary) << image;
  }
  EXPECT_EQ(server.Terminate(), 0);
}

}  // namespace
}  // namespace gs::e2e
