// `tensorcal console` as its users meet it: a forked tensorcald on the simulated
// survey with three targets (config/sim-rig-demo.toml), the console's own
// process on its stream, and headless Chromium reading the page (--dump-dom,
// --screenshot, the page's console messages); the token rules through real
// HTTP requests; every rig on a real mosquitto broker.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "console_runner.h"
#include "daemon_runner.h"
#include "formats/atomic_file.h"
#include "loopback_port.h"
#include "mosquitto_broker.h"
#include "png_image.h"
#include "stream_client.h"
#include "temp_dir.h"

namespace tensorcal {
namespace {

namespace fs = std::filesystem;
using testing::Attribute;
using testing::Chromium;
using testing::ConsoleProcess;
using testing::Daemon;
using testing::TempDir;
using testing::WaitFor;

constexpr const char* kToken = "tc-console-0123456789abcdef";

// The demo's rig (config/sim-rig-demo.toml) in a folder of the test's, its
// stream on a free port; the extras go into [platform], the end and [stream].
fs::path DemoRig(const fs::path& dir, const std::string& platform_extra = "",
                 const std::string& extra = "", const std::string& stream_extra = "") {
  auto text = formats::ReadFile(TENSORCAL_SOURCE_DIR "/config/sim-rig-demo.toml");
  EXPECT_TRUE(text.ok());
  std::string t = text.ok() ? *text : "";
  t = std::regex_replace(t, std::regex(R"(state_dir = "[^"]*")"),
                         "state_dir = \"" + (dir / "state").string() + "\"");
  t = std::regex_replace(t, std::regex(R"(listen = "127.0.0.1:4850")"),
                         "listen = \"127.0.0.1:0\"\n" + stream_extra);
  t = std::regex_replace(t, std::regex(R"(endpoint = "tcp://127.0.0.1:0")"),
                         "endpoint = \"tcp://127.0.0.1:0\"\n" + platform_extra);
  const fs::path p = dir / "rig.toml";
  std::ofstream(p) << t << "\n" << extra;
  return p;
}

fs::path TokenFile(const fs::path& dir, const std::string& name, const std::string& token,
                   mode_t mode = 0600) {
  const fs::path p = dir / name;
  std::ofstream(p) << token << "\n";
  chmod(p.c_str(), mode);
  return p;
}

nlohmann::json State(int port) {
  httplib::Client c("127.0.0.1", port);
  const auto r = c.Get("/api/state");
  if (!r || r->status != 200) return nlohmann::json();
  return nlohmann::json::parse(r->body, nullptr, false);
}

// A board item of the rig's board in /api/state (null when none).
nlohmann::json BoardItem(const nlohmann::json& state, const std::string& device) {
  if (!state.is_object() || state["rigs"].empty()) return nlohmann::json();
  for (const auto& b : state["rigs"][0]["board"])
    if (b["device"] == device) return b;
  return nlohmann::json();
}

// Console messages of the page that are errors (or any message at all from a
// script that failed).
std::vector<std::string> Errors(const Chromium::Page& p) {
  std::vector<std::string> e;
  for (const std::string& l : p.console)
    if (l.find("ERROR") != std::string::npos || l.find("Uncaught") != std::string::npos ||
        l.find("Error") != std::string::npos)
      e.push_back(l);
  return e;
}

using testing::Image;
using testing::ReadPng;

int Posture(const std::string& dom) {
  const std::string p = Attribute(dom, R"(div id="session-line")", "data-posture");
  return p.empty() ? -1 : std::stoi(p);
}

// The token rules: off loopback the console needs a token file; with one,
// every request carries it in a header or the login cookie, never in a URL.
TEST(ConsoleTokens, OffLoopbackWithoutATokenFileTheConsoleRefusesToStart) {
  TempDir tmp("console-tokens");
  const auto r = testing::Tensorcal("console --connect 127.0.0.1:4850 --listen 0.0.0.0:" +
                                    std::to_string(testing::FreeLoopbackPort()));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("is not a loopback address: it needs --token-file"),
            std::string::npos)
      << r.err;
  // A token file others can read is refused too, naming it.
  const fs::path open_file = TokenFile(tmp.path(), "open.token", kToken, 0644);
  const auto o = testing::Tensorcal(
      "console --connect 127.0.0.1:4850 --listen 0.0.0.0:0 "
      "--token-file '" +
      open_file.string() + "'");
  EXPECT_EQ(o.code, 1);
  EXPECT_NE(o.err.find(open_file.string() + ": readable by group or others"),
            std::string::npos)
      << o.err;
}

TEST(ConsoleTokens, EveryRequestCarriesTheTokenInAHeaderOrACookieNeverInAUrl) {
  TempDir tmp("console-tokens");
  const fs::path token = TokenFile(tmp.path(), "console.token", kToken);
  // Off loopback (every address), with the token: it starts; the test asks on
  // loopback, which that listener serves too.
  ConsoleProcess console({"--connect", "127.0.0.1:1", "--listen", "0.0.0.0:0",
                          "--token-file", token.string()},
                         tmp.path() / "console.log");
  const int port = console.Port();
  ASSERT_GT(port, 0) << console.Log();
  httplib::Client c("127.0.0.1", port);
  const std::string right = std::string("Bearer ") + kToken;
  for (const char* path : {"/", "/api/state", "/events"}) {
    auto missing = c.Get(path);
    ASSERT_TRUE(missing) << path;
    EXPECT_EQ(missing->status, 401) << path;
    auto wrong = c.Get(path, {{"Authorization", "Bearer not-the-token-at-all"}});
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 401) << path;
    auto wrong_cookie =
        c.Get(path, {{"Cookie", "tensorcal_console=nope-nope-nope-nope"}});
    ASSERT_TRUE(wrong_cookie);
    EXPECT_EQ(wrong_cookie->status, 401) << path;
    // The right token in the URL is refused, with or without the header.
    for (const std::string q : {"?token=", "?access_token=", "?x="}) {
      auto url = c.Get(std::string(path) + q + kToken);
      ASSERT_TRUE(url);
      EXPECT_EQ(url->status, 401) << path << q;
      EXPECT_NE(url->body.find("a token in a URL is refused"), std::string::npos);
      auto both = c.Get(std::string(path) + q + kToken, {{"Authorization", right}});
      ASSERT_TRUE(both);
      EXPECT_EQ(both->status, 401) << path << q;
    }
  }
  // The page without a token is the sign-in form.
  auto page = c.Get("/");
  EXPECT_NE(page->body.find("<form method=\"post\" action=\"/login\">"),
            std::string::npos);
  EXPECT_EQ(page->get_header_value("WWW-Authenticate"),
            "Bearer realm=\"tensorcal console\"");
  // With the header: served.
  auto ok = c.Get("/api/state", {{"Authorization", right}});
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
  EXPECT_EQ(nlohmann::json::parse(ok->body)["mode"], "connect");
  auto ok_page = c.Get("/", {{"Authorization", right}});
  EXPECT_EQ(ok_page->status, 200);
  EXPECT_NE(ok_page->body.find("id=\"board\""), std::string::npos);
  // The form: a wrong token is 401; the right one sets the cookie that then
  // opens every page.
  auto bad_login = c.Post("/login", "token=wrong-wrong-wrong-wrong",
                          "application/x-www-form-urlencoded");
  ASSERT_TRUE(bad_login);
  EXPECT_EQ(bad_login->status, 401);
  EXPECT_FALSE(bad_login->has_header("Set-Cookie"));
  auto login = c.Post("/login", std::string("token=") + kToken,
                      "application/x-www-form-urlencoded");
  ASSERT_TRUE(login);
  EXPECT_EQ(login->status, 303);
  const std::string cookie = login->get_header_value("Set-Cookie");
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos) << cookie;
  EXPECT_NE(cookie.find("SameSite=Strict"), std::string::npos) << cookie;
  const std::string pair = cookie.substr(0, cookie.find(';'));
  auto with_cookie = c.Get("/api/state", {{"Cookie", "theme=dark; " + pair}});
  ASSERT_TRUE(with_cookie);
  EXPECT_EQ(with_cookie->status, 200);
  // A token posted to the form in its URL is refused as well.
  auto url_login = c.Post((std::string("/login?token=") + kToken).c_str(), "",
                          "application/x-www-form-urlencoded");
  ASSERT_TRUE(url_login);
  EXPECT_EQ(url_login->status, 401);
  // A cross-site form carrying the cookie does not acknowledge alarms.
  auto cross = c.Post("/api/ack", {{"Cookie", pair}, {"Origin", "http://evil.example"}},
                      "", "text/plain");
  ASSERT_TRUE(cross);
  EXPECT_EQ(cross->status, 403);
  // No start action without the daemon's control token.
  auto start = c.Post("/api/start-session", {{"Authorization", right}}, "", "text/plain");
  ASSERT_TRUE(start);
  EXPECT_EQ(start->status, 403);
  // The refusals are logged; a clean stop on SIGTERM.
  EXPECT_NE(console.Log().find("401"), std::string::npos);
  console.Signal(SIGTERM);
  EXPECT_EQ(console.Wait(10), 0) << console.Log();
}

// The whole page in a real browser against a forked daemon on the demo's
// simulated survey: devices, the session's postures rising, the chart and the
// track drawn, each target's row within 5 s of its TARGET line, no script errors.
TEST(ConsoleBrowser, ShowsAForkedDaemonsDevicesSessionChartTrackAndTargets) {
  if (!Chromium::Available()) GTEST_SKIP() << "chromium is not installed";
  TempDir tmp("console-browser");
  const fs::path d = tmp.path();
  Daemon daemon(DemoRig(d), d / "daemon.log");
  ASSERT_GT(daemon.Port(), 0) << daemon.Log();
  testing::StreamClient targets(daemon.Port(),
                                150);  // the test's own look at TARGET lines
  ConsoleProcess console({"--connect", "127.0.0.1:" + std::to_string(daemon.Port()),
                          "--listen", "127.0.0.1:0", "--disk", d.string(),
                          "--sessions-dir", (d / "state" / "sessions").string()},
                         d / "console.log");
  ASSERT_GT(console.Port(), 0) << console.Log();
  const Chromium browser(d);

  // Every device up, the session under way.
  ASSERT_TRUE(WaitFor(
      [&] { return BoardItem(State(console.Port()), "platform")["state"] == "ok"; }, 10))
      << console.Log();
  const Chromium::Page first = browser.DumpDom(console.Url());
  ASSERT_EQ(first.code, 0);
  for (const char* dev : {"adc", "platform", "tmi", "gnss", "capture", "stream"}) {
    EXPECT_EQ(
        Attribute(first.dom, std::string("li data-device=\"") + dev + "\"", "data-state"),
        "ok")
        << dev << "\n"
        << first.dom;
  }
  // The disk's state is this machine's (how full its /tmp is), not the rig's: the
  // row must be there, graded, naming the folder it measured.
  EXPECT_THAT(Attribute(first.dom, "li data-device=\"disk\"", "data-state"),
              ::testing::AnyOf("ok", "warn", "fail"))
      << first.dom;
  EXPECT_THAT(first.dom, ::testing::HasSubstr("% used (" + d.string() + ")"));
  EXPECT_EQ(Attribute(first.dom, R"(li data-device="clock")", "data-group"), "gnss");
  EXPECT_TRUE(Errors(first).empty()) << Errors(first)[0];
  const int p1 = Posture(first.dom);
  EXPECT_GE(p1, 0) << first.dom;
  std::this_thread::sleep_for(std::chrono::seconds(5));
  const Chromium::Page second = browser.DumpDom(console.Url());
  EXPECT_GT(Posture(second.dom), p1) << second.dom;
  EXPECT_EQ(Attribute(second.dom, R"(div id="session-line")", "data-of"), "20");

  // Each target's row within 5 s of its TARGET line, with its depth and σ.
  const nlohmann::json t = targets.Next("TARGET");
  ASSERT_FALSE(t.is_null()) << daemon.Log();
  const auto seen = std::chrono::steady_clock::now();
  const std::string row = "tr data-target=\"" + std::to_string(t["id"].get<int>()) + "\"";
  std::string dom;
  while (std::chrono::steady_clock::now() - seen < std::chrono::seconds(5)) {
    dom = browser.DumpDom(console.Url()).dom;
    if (std::regex_search(dom, std::regex("<" + row))) break;
  }
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - seen).count();
  ASSERT_TRUE(std::regex_search(dom, std::regex("<" + row))) << dom;
  EXPECT_LE(took, 5.0);
  std::smatch m;
  ASSERT_TRUE(
      std::regex_search(dom, m, std::regex("<" + row + R"(>((?:<td>[^<]*</td>)+))")));
  char depth[32];
  std::snprintf(depth, sizeof depth, "<td>%.2f</td>", t["depth_m"].get<double>());
  EXPECT_NE(m[1].str().find(depth), std::string::npos) << m[1] << " " << t.dump();
  EXPECT_TRUE(std::regex_search(dom, std::regex(R"(<g data-target=")")));
  // The session is over (the rig drives): its verdict and its report's link.
  EXPECT_EQ(Attribute(dom, R"(div id="session-verdict")", "data-verdict"), "pass") << dom;
  EXPECT_NE(dom.find("<a href=\"/sessions/demo/report.html\">"), std::string::npos);
  httplib::Client http("127.0.0.1", console.Port());
  auto report = http.Get("/sessions/demo/report.html");
  ASSERT_TRUE(report);
  EXPECT_EQ(report->status, 200);
  EXPECT_NE(report->body.find("<html"), std::string::npos);
  auto outside = http.Get("/sessions/../../etc/passwd/report.html");
  ASSERT_TRUE(outside);
  EXPECT_EQ(outside->status, 404);

  // The screenshot: ink in the chart (TMI and √(−I₁)) and on the map (the
  // track, the target), in their colours (console/assets/console.js).
  const fs::path png = d / "console.png";
  const Chromium::Page shot = browser.Screenshot(console.Url(), png, 1200, 1300);
  const Image img = ReadPng(png);
  ASSERT_GT(img.w, 0);
  EXPECT_GT(img.Count(0x1c, 0x7e, 0xd6), 300) << "TMI line";
  EXPECT_GT(img.Count(0xd9, 0x48, 0x0f), 300) << "invariant line";
  EXPECT_GT(img.Count(0x2b, 0x8a, 0x3e), 300) << "track";
  EXPECT_GT(img.Count(0xa6, 0x1e, 0x4d), 80) << "target";
  EXPECT_TRUE(Errors(shot).empty()) << Errors(shot)[0];
}

// The alarms: the simulated platform goes silent mid-session; the page shows
// it until acknowledged, then as acknowledged.
TEST(ConsoleBrowser, AlarmsComeOnWhenThePlatformGoesSilentAndClearAfterAcknowledging) {
  if (!Chromium::Available()) GTEST_SKIP() << "chromium is not installed";
  TempDir tmp("console-alarms");
  const fs::path d = tmp.path();
  Daemon daemon(DemoRig(d, "sim_silent_after_s = 3\n"), d / "daemon.log");
  ASSERT_GT(daemon.Port(), 0) << daemon.Log();
  // No --disk: how full this machine's /tmp is must not raise an alarm here.
  ConsoleProcess console({"--connect", "127.0.0.1:" + std::to_string(daemon.Port()),
                          "--listen", "127.0.0.1:0"},
                         d / "console.log");
  ASSERT_GT(console.Port(), 0) << console.Log();
  const Chromium browser(d);
  const Chromium::Page before = browser.DumpDom(console.Url());
  EXPECT_EQ(Attribute(before.dom, R"(section id="alarms")", "data-unacked"), "0")
      << before.dom;
  ASSERT_TRUE(WaitFor(
      [&] { return BoardItem(State(console.Port()), "platform")["state"] == "fail"; },
      30))
      << daemon.Log();
  const Chromium::Page on = browser.DumpDom(console.Url());
  EXPECT_EQ(Attribute(on.dom, R"(li data-device="platform")", "data-state"), "fail");
  EXPECT_NE(Attribute(on.dom, R"(section id="alarms")", "data-unacked"), "0");
  EXPECT_EQ(Attribute(on.dom, R"(li data-alarm="device:platform")", "data-acked"),
            "false")
      << on.dom;
  EXPECT_TRUE(Errors(on).empty()) << Errors(on)[0];
  // What the Acknowledge button sends (console.js): a same-origin POST.
  httplib::Client c("127.0.0.1", console.Port());
  auto ack = c.Post("/api/ack?rig=rig",
                    {{"Origin", "http://127.0.0.1:" + std::to_string(console.Port())}},
                    "", "text/plain");
  ASSERT_TRUE(ack);
  EXPECT_EQ(ack->status, 200);
  const Chromium::Page after = browser.DumpDom(console.Url());
  EXPECT_EQ(Attribute(after.dom, R"(section id="alarms")", "data-unacked"), "0")
      << after.dom;
  EXPECT_EQ(Attribute(after.dom, R"(li data-alarm="device:platform")", "data-acked"),
            "true");
  EXPECT_NE(console.Log().find("alarms acknowledged"), std::string::npos);
}

// --mqtt: every rig on the broker, a row each, and a click into each.
TEST(ConsoleMqtt, ARowPerRigOnTheBrokerAndAClickIntoEach) {
  if (!Chromium::Available()) GTEST_SKIP() << "chromium is not installed";
  TempDir tmp("console-mqtt");
  const fs::path d = tmp.path();
  testing::Broker broker(d);
  ASSERT_TRUE(broker.Start());
  std::vector<std::unique_ptr<Daemon>> rigs;
  for (const std::string id : {"north", "south"}) {
    fs::create_directories(d / id);
    rigs.push_back(std::make_unique<Daemon>(
        DemoRig(d / id, "",
                "[mqtt]\nenabled = true\nbroker = \"mqtt://127.0.0.1:" +
                    std::to_string(broker.port()) + "\"\nrig_id = \"" + id + "\"\n"),
        d / id / "daemon.log"));
    ASSERT_GT(rigs.back()->Port(), 0) << rigs.back()->Log();
  }
  ConsoleProcess console({"--mqtt", "mqtt://127.0.0.1:" + std::to_string(broker.port()),
                          "--listen", "127.0.0.1:0"},
                         d / "console.log");
  ASSERT_GT(console.Port(), 0) << console.Log();
  ASSERT_TRUE(WaitFor(
      [&] {
        const nlohmann::json s = State(console.Port());
        if (!s.is_object() || s["rigs"].size() != 2) return false;
        for (const auto& r : s["rigs"])
          if (r["board"].size() < 5) return false;  // its STATUS is in
        return true;
      },
      20))
      << console.Log();
  const Chromium browser(d);
  const Chromium::Page all = browser.DumpDom(console.Url());
  EXPECT_FALSE(Attribute(all.dom, R"(tr data-rig="north")", "data-state").empty())
      << all.dom;
  EXPECT_FALSE(Attribute(all.dom, R"(tr data-rig="south")", "data-state").empty());
  EXPECT_TRUE(Errors(all).empty()) << Errors(all)[0];
  // The row's click sets #rig=ID; that page shows that rig.
  const Chromium::Page south = browser.DumpDom(console.Url() + "#rig=south");
  EXPECT_EQ(Attribute(south.dom, R"(tr data-rig="south")", "data-selected"), "true")
      << south.dom;
  EXPECT_NE(south.dom.find("<span id=\"rig-name\">(south)</span>"), std::string::npos);
  EXPECT_EQ(Attribute(south.dom, R"(li data-device="adc")", "data-state"), "ok");
  // Anyone on the broker can publish: lines of the wrong shape, wrong types and
  // no JSON at all are a rig row with nothing to show, never the console's end.
  const std::string pub =
      "mosquitto_pub -h 127.0.0.1 -p " + std::to_string(broker.port());
  for (
      const std::string payload :
      {R"({"class":"STATUS","devices":5,"outputs":{"mqtt":7},"counters":"x","gnss":{"fix":"3","state":1},"clock":[],"disk":{"used_pct":"full"}})",
       R"({"class":"SESSION","posture":"x","of":[1],"name":2})",
       R"({"class":"TARGET","id":"one","lat":"x"})",
       R"({"class":"TENSOR","G":[[1],[2]],"lat":1})", R"({"class":7})", "not json"}) {
    const auto r =
        testing::RunCommand(pub + " -t tensorcal/odd/status -m '" + payload + "'");
    ASSERT_EQ(r.code, 0) << r.all();
  }
  ASSERT_TRUE(WaitFor([&] { return State(console.Port())["rigs"].size() == 3; }, 10))
      << console.Log();
  const Chromium::Page odd = browser.DumpDom(console.Url() + "#rig=odd");
  EXPECT_FALSE(Attribute(odd.dom, R"(tr data-rig="odd")", "data-state").empty());
  EXPECT_TRUE(Errors(odd).empty()) << Errors(odd)[0];
  EXPECT_EQ(console.Wait(0), -1) << console.Log();  // still running
}

// The one action: "start the configured session now", through the console to
// the daemon's stream command, accepted only with the daemon's own token, logged.
TEST(ConsoleControl, StartSessionGoesThroughTheDaemonsControlTokenAndIsLogged) {
  TempDir tmp("console-control");
  const fs::path d = tmp.path();
  const fs::path control = TokenFile(d, "control.token", "daemon-control-token-0123");
  Daemon daemon(DemoRig(d, "", "", "control_token_file = \"" + control.string() + "\"\n"),
                d / "daemon.log");
  ASSERT_GT(daemon.Port(), 0) << daemon.Log();
  // On the stream itself: no token, a wrong one, the right one.
  testing::StreamClient s(daemon.Port());
  s.Send(R"({"cmd":"start_session"})"
         "\n");
  nlohmann::json r = s.Next("ERROR");
  EXPECT_EQ(r["message"], "start_session: wrong control token") << r.dump();
  s.Send(R"({"cmd":"start_session","token":"daemon-control-token-0124"})"
         "\n");
  r = s.Next("ERROR");
  EXPECT_EQ(r["message"], "start_session: wrong control token") << r.dump();
  s.Send(R"({"cmd":"start_session","token":"daemon-control-token-0123"})"
         "\n");
  r = s.Next("CONTROL");
  EXPECT_EQ(r["result"], "requested") << r.dump();
  // The demo's session is running already: the daemon says so rather than
  // starting a second one.
  ASSERT_TRUE(WaitFor(
      [&] {
        return daemon.Log().find("start_session: session demo is already running") !=
               std::string::npos;
      },
      5))
      << daemon.Log();
  // Through the console: its button's request reaches the daemon with the token.
  ConsoleProcess console(
      {"--connect", "127.0.0.1:" + std::to_string(daemon.Port()), "--listen",
       "127.0.0.1:0", "--control-token-file", control.string()},
      d / "console.log");
  ASSERT_GT(console.Port(), 0) << console.Log();
  ASSERT_TRUE(WaitFor([&] { return State(console.Port())["control"] == true; }, 5));
  httplib::Client c("127.0.0.1", console.Port());
  auto start = c.Post("/api/start-session?rig=rig",
                      {{"Origin", "http://127.0.0.1:" + std::to_string(console.Port())}},
                      "", "text/plain");
  ASSERT_TRUE(start);
  EXPECT_EQ(start->status, 202);
  ASSERT_TRUE(WaitFor(
      [&] {
        const std::string log = daemon.Log();
        size_t n = 0;
        for (size_t at = 0; (at = log.find("start_session with the control token", at)) !=
                            std::string::npos;
             ++at)
          ++n;
        return n >= 2;
      },
      5))
      << daemon.Log();
  EXPECT_NE(console.Log().find("start of the configured session asked"),
            std::string::npos);
  // The daemon's answer reaches the page's snapshot.
  ASSERT_TRUE(WaitFor(
      [&] {
        const nlohmann::json st = State(console.Port());
        return st["rigs"][0].contains("control") &&
               st["rigs"][0]["control"]["result"] == "requested";
      },
      5));
  // A daemon without the key refuses the command, and says why.
  TempDir tmp2("console-control-off");
  Daemon plain(DemoRig(tmp2.path()), tmp2.path() / "daemon.log");
  ASSERT_GT(plain.Port(), 0) << plain.Log();
  testing::StreamClient p(plain.Port());
  p.Send(R"({"cmd":"start_session","token":"daemon-control-token-0123"})"
         "\n");
  r = p.Next("ERROR");
  EXPECT_EQ(r["message"],
            "start_session: no [stream] control_token_file: control commands are off");
}

}  // namespace
}  // namespace tensorcal
