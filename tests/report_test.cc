// The calibration report: self-contained, verdict first, and every plot drawn
// when headless Chromium renders it (screenshot pixels, not just markup).
#include "report/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "tests/cli_runner.h"
#include "tests/png_image.h"
#include "tests/sim_helpers.h"

namespace tensorcal {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

using Shell = testing::CommandResult;

Shell Sh(const std::string& cmd, const fs::path& dir) {
  return testing::RunCommand(cmd, dir);
}

// Headless Chromium as the operator's field laptop would show the page.
class Browser {
 public:
  static bool Available() { return fs::exists(kChromium); }
  explicit Browser(fs::path dir) : dir_(std::move(dir)) {}

  // Renders a copy of the page with a probe script appended; returns what the
  // probe saw: the resources the page fetched and each plot's box and ink.
  nlohmann::json Probe(const fs::path& page) {
    std::string html = Slurp(page);
    const std::string probe = R"(<script>
window.addEventListener('load', () => {
  const out = {resources: performance.getEntriesByType('resource').map(e => e.name),
               height: document.documentElement.scrollHeight, plots: []};
  document.querySelectorAll('figure svg').forEach(svg => {
    const r = svg.getBoundingClientRect();
    let len = 0;
    svg.querySelectorAll('path').forEach(p => { try { len += p.getTotalLength(); } catch (e) {} });
    out.plots.push({x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height, ink: len});
  });
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>)";
    html.insert(html.rfind("</body>"), probe);
    const fs::path copy = dir_ / ("probe-" + page.filename().string());
    std::ofstream(copy) << html;
    const Shell r =
        Sh(Cmd("--virtual-time-budget=5000 --dump-dom file://" + copy.string()), dir_);
    std::smatch m;
    if (!std::regex_search(r.out, m, std::regex("<pre id=\"probe\">(.*?)</pre>"))) {
      return nlohmann::json();
    }
    std::string text = m[1];
    text = std::regex_replace(text, std::regex("&quot;"), "\"");
    text = std::regex_replace(text, std::regex("&amp;"), "&");
    return nlohmann::json::parse(text);
  }

  // Screenshot of the whole page; returns Chromium's console lines.
  std::vector<std::string> Screenshot(const fs::path& page, int height,
                                      const fs::path& png) {
    const Shell r = Sh(
        Cmd("--enable-logging=stderr --v=0 --window-size=1000," + std::to_string(height) +
            " --screenshot=" + png.string() + " file://" + page.string()),
        dir_);
    std::vector<std::string> console;
    std::istringstream in(r.err);
    for (std::string l; std::getline(in, l);) {
      if (l.find(":CONSOLE") != std::string::npos) console.push_back(l);
    }
    return console;
  }

 private:
  static constexpr const char* kChromium = "/usr/bin/chromium";
  std::string Cmd(const std::string& args) const {
    return std::string(kChromium) +
           " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
           "--disable-background-networking --disable-component-update --disable-sync "
           "--hide-scrollbars --force-device-scale-factor=1 --user-data-dir=" +
           (dir_ / "chromium-profile").string() + " " + args;
  }
  fs::path dir_;
};

using testing::Image;
using testing::ReadPng;

class Report : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("tensorcal-report-" + std::to_string(getpid()));
    fs::create_directories(dir_);
    std::ofstream(dir_ / "outliers.toml") << "seed = 3\n[outliers]\nfraction = 0.05\n";
    std::ofstream(dir_ / "one-axis.toml")
        << "[plan]\nbuiltin = \"none\"\n[[plan.step]]\nkind = \"sweep\"\naxis = \"z\"\n"
           "step_deg = 10\ncount = 36\n";
    // Postures over 10..30 °C from the sensors' true drift.
    std::ofstream(dir_ / "temp.toml")
        << "seed = 4\n[temperature]\nreference_C = 20\nstart_C = 10\n"
           "ramp_C_per_h = 50\nhead_offset_C = [0, 0.3, -0.2, 1.5]\n"
        << testing::kHeadDriftToml;
    const std::string tc = "'" TENSORCAL_CLI "'";
    for (const char* c :
         {"simulate --config outliers.toml --out pass.csv",
          "calibrate --postures pass.csv --out pass.json",
          "simulate --paper --seed 8 --out again.csv",
          "calibrate --postures again.csv --out again.json",
          "simulate --config one-axis.toml --out fail.csv",
          "calibrate --postures fail.csv --out fail.json",
          "report --calibration pass.json --postures pass.csv --previous again.json "
          "--out pass.html",
          "report --calibration fail.json --postures fail.csv --out fail.html",
          "simulate --config temp.toml --out temp.csv",
          "calibrate --postures temp.csv --out temp.json",
          "report --calibration temp.json --postures temp.csv --out temp.html"}) {
      const Shell r = Sh(tc + " " + c, dir_);
      ASSERT_TRUE(r.code == 0 ||
                  (r.code == 3 && std::string(c).find("fail.csv") != std::string::npos))
          << c << ": " << r.err;
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  // Renders a page in Chromium and checks it the way an operator would need it.
  // `plots`: ten, and an eleventh with a temperature model.
  static void ExpectRendersCompletely(const fs::path& page, const std::string& shot_name,
                                      size_t plots = 10) {
    Browser b(dir_);
    const nlohmann::json probe = b.Probe(page);
    ASSERT_TRUE(probe.is_object()) << "the probe did not run";
    EXPECT_TRUE(probe["resources"].empty())
        << "the page fetched " << probe["resources"].dump();
    ASSERT_EQ(probe["plots"].size(), plots);
    const fs::path png = dir_ / shot_name;
    const std::vector<std::string> console =
        b.Screenshot(page, probe["height"].get<int>(), png);
    EXPECT_TRUE(console.empty()) << console.front();
    const Image img = ReadPng(png);
    ASSERT_GT(img.w, 0) << "no screenshot";
    for (const auto& p : probe["plots"]) {
      EXPECT_GT(p["w"].get<double>(), 600);
      EXPECT_GT(p["h"].get<double>(), 200);
      EXPECT_GT(p["ink"].get<double>(), 2000) << "a plot has (almost) no lines";
      const double ink = img.Ink(int(p["x"].get<double>()), int(p["y"].get<double>()),
                                 int(p["w"].get<double>()), int(p["h"].get<double>()));
      EXPECT_GT(ink, 0.03) << "a plot is blank in the screenshot at y=" << p["y"];
    }
    if (const char* keep = std::getenv("TENSORCAL_SCREENSHOT_DIR")) {
      fs::copy_file(png, fs::path(keep) / shot_name,
                    fs::copy_options::overwrite_existing);
    }
  }

  static fs::path dir_;
};
fs::path Report::dir_;

TEST_F(Report, IsOneSelfContainedFile) {
  for (const char* name : {"pass.html", "fail.html", "temp.html"}) {
    const std::string html = Slurp(dir_ / name);
    EXPECT_EQ(html.find("<script"), std::string::npos) << name;
    EXPECT_EQ(html.find("@import"), std::string::npos) << name;
    // Every src/href is an in-page reference; xmlns declarations name, not load.
    const std::regex ref(R"((?:\s|^)(?:src|href|xlink:href)\s*=\s*["']([^"']*))");
    for (auto it = std::sregex_iterator(html.begin(), html.end(), ref);
         it != std::sregex_iterator(); ++it) {
      EXPECT_EQ((*it)[1].str().substr(0, 1), "#") << name << ": " << (*it)[0];
    }
    const std::regex url(R"(url\(\s*['"]?([^)'"]*))");
    for (auto it = std::sregex_iterator(html.begin(), html.end(), url);
         it != std::sregex_iterator(); ++it) {
      EXPECT_EQ((*it)[1].str().substr(0, 1), "#") << name << ": " << (*it)[0];
    }
  }
}

TEST_F(Report, VerdictAndReasonsComeBeforeAnyPlot) {
  const std::string pass = Slurp(dir_ / "pass.html");
  const std::string fail = Slurp(dir_ / "fail.html");
  EXPECT_LT(pass.find("<span class=\"word\">PASS</span>"), pass.find("<svg"));
  EXPECT_THAT(pass, HasSubstr("Every quality gate passed."));
  const size_t reasons = fail.find("<ol id=\"reasons\">");
  ASSERT_NE(reasons, std::string::npos);
  EXPECT_LT(fail.find("<span class=\"word\">FAIL</span>"), reasons);
  EXPECT_LT(reasons, fail.find("<svg"));
  EXPECT_THAT(
      fail.substr(reasons, 600),
      HasSubstr(
          "<li>postures do not span the sphere: the field direction hardly varies"));
  EXPECT_THAT(
      fail,
      HasSubstr("a set of rotations about one axis cannot separate bias from scale"));
}

TEST_F(Report, ShowsParametersOutliersInputsAndTheChangeFromThePrevious) {
  const std::string html = Slurp(dir_ / "pass.html");
  const nlohmann::json cal = nlohmann::json::parse(Slurp(dir_ / "pass.json"));
  ASSERT_FALSE(cal["outliers"].empty());
  std::string ids;
  for (const auto& id : cal["outliers"])
    ids += (ids.empty() ? "" : " ") + std::to_string(id.get<int>());
  EXPECT_THAT(html, HasSubstr("excluded as outliers: " + ids + ")"));
  EXPECT_THAT(html, HasSubstr("<td class=\"l\">θ (°)</td>"));
  EXPECT_THAT(html, HasSubstr(" ± "));
  EXPECT_THAT(html, HasSubstr("<table id=\"changes\">"));
  EXPECT_THAT(html, HasSubstr("again.json"));
  EXPECT_THAT(html, HasSubstr(formats::Digest(Slurp(dir_ / "pass.csv"))));
  EXPECT_THAT(html, HasSubstr("<td class=\"l\">TMI drift (linear fit)</td>"));
  EXPECT_THAT(html, HasSubstr("<td class=\"l\">software</td><td class=\"l\">tensorcal "));
  // The same rig calibrated twice: its parameters agree within their uncertainty.
  const std::regex z(R"(<td(?: class="big")?>(-?[0-9.]+)</td>)");
  const std::string table = html.substr(html.find("<table id=\"changes\">"));
  int cells = 0, big = 0;
  for (auto it =
           std::sregex_iterator(table.begin(), table.begin() + table.find("</table>"), z);
       it != std::sregex_iterator(); ++it) {
    ++cells;
    if (std::abs(std::stod((*it)[1])) > 4) ++big;
  }
  EXPECT_GT(cells, 48);
  EXPECT_LE(big, 4);
}

TEST_F(Report, RendersInHeadlessChromiumWithEveryPlotDrawn) {
  if (!Browser::Available())
    GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  ExpectRendersCompletely(dir_ / "pass.html", "report-pass.png");
  ExpectRendersCompletely(dir_ / "fail.html", "report-fail.png");
}

// The browser checks above can fail: a page that fetches, logs an error, or has
// a blank plot is caught by the same probes.
// With a temperature model, the TMI error against temperature before
// and after the compensation is one more plot, drawn like the others, and the
// Temperature section keeps its tables of coefficients ± σ and of errors by bin.
TEST_F(Report, ATemperatureModelAddsItsPlotAndKeepsItsTables) {
  const std::string html = Slurp(dir_ / "temp.html");
  EXPECT_THAT(html, HasSubstr("id=\"temperature-coefficients\""));
  EXPECT_THAT(html, HasSubstr("id=\"temperature-tmi\""));
  EXPECT_THAT(html, HasSubstr(" ± "));
  EXPECT_THAT(html, HasSubstr("id=\"plot-11\""));
  EXPECT_THAT(html,
              HasSubstr("TMI error of each sensor against the posture's temperature"));
  EXPECT_THAT(html, HasSubstr("coefficients fitted"));
  const std::string plain = Slurp(dir_ / "pass.html");
  EXPECT_THAT(plain, ::testing::Not(HasSubstr("id=\"plot-11\"")));
  if (!Browser::Available())
    GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  ExpectRendersCompletely(dir_ / "temp.html", "report-temperature.png", 11);
}

TEST_F(Report, TheBrowserChecksCatchABrokenPage) {
  if (!Browser::Available())
    GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  std::ofstream(dir_ / "broken.html")
      << "<html><body><img src=\"http://example.invalid/a.png\">"
         "<script>console.error('boom')</script><figure><svg width=\"700\" "
         "height=\"300\">"
         "<path d=\"M0 0\"/></svg></figure></body></html>";
  Browser b(dir_);
  const nlohmann::json probe = b.Probe(dir_ / "broken.html");
  ASSERT_TRUE(probe.is_object());
  EXPECT_EQ(probe["resources"].size(), 1u);
  ASSERT_EQ(probe["plots"].size(), 1u);
  EXPECT_LT(probe["plots"][0]["ink"].get<double>(), 1);
  const std::vector<std::string> console =
      b.Screenshot(dir_ / "broken.html", 600, dir_ / "broken.png");
  ASSERT_EQ(console.size(), 1u);
  EXPECT_THAT(console[0], HasSubstr("boom"));
  const Image img = ReadPng(dir_ / "broken.png");
  const auto& p = probe["plots"][0];
  EXPECT_LT(img.Ink(int(p["x"].get<double>()), int(p["y"].get<double>()), 700, 300),
            0.01);
}

TEST_F(Report, BadInputIsAClearErrorAndWritesNothing) {
  const std::string tc = "'" TENSORCAL_CLI "'";
  Shell r =
      Sh(tc + " report --calibration nope.json --postures pass.csv --out x.html", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("nope.json: cannot open"));
  std::ofstream(dir_ / "alien.json") << R"({"format": "tensorcal-calibration/9"})";
  r = Sh(tc + " report --calibration alien.json --postures pass.csv --out x.html", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("alien.json: unknown format 'tensorcal-calibration/9'"));
  r = Sh(tc + " report --calibration pass.json --postures again.csv --out x.html", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("again.csv does not match the calibration: its digest"));
  r = Sh(tc + " report --calibration pass.json --postures fail.csv --out x.html", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("fail.csv does not match the calibration"));
  EXPECT_FALSE(fs::exists(dir_ / "x.html"));
}

TEST_F(Report, AMissingPlotterIsNamed) {
  report::ReportInputs in;
  in.calibration = *formats::ReadCalibrationJson((dir_ / "pass.json").string());
  in.postures = formats::ReadPostureCsv((dir_ / "pass.csv").string())->postures;
  in.postures_name = "pass.csv";
  report::ReportOptions opt;
  opt.gnuplot = "/nonexistent/gnuplot";
  const Result<std::string> html = report::RenderReport(in, opt);
  ASSERT_FALSE(html);
  EXPECT_THAT(html.error(), HasSubstr("gnuplot not found"));
}

}  // namespace
}  // namespace tensorcal
