// The daemon's configuration.
#include "daemon/config.h"

#include <toml++/toml.h>

#include <set>

#include "drivers/registry.h"
#include "formats/atomic_file.h"

namespace tensorcal::daemon {
namespace {

// Reads typed values out of a table, collecting every problem.
class Reader {
 public:
  Reader(std::string name, std::vector<std::string>* problems)
      : name_(std::move(name)), p_(problems) {}

  void Problem(const toml::node* n, const std::string& key, const std::string& what) {
    const int line = n ? static_cast<int>(n->source().begin.line) : 0;
    p_->push_back(name_ + (line ? ":" + std::to_string(line) : "") + ": " + key + ": " +
                  what);
  }

  // Checks a table's keys and returns it (nullptr when absent or not a table).
  const toml::table* Table(const toml::table& root, const char* key,
                           std::initializer_list<const char*> allowed) {
    const toml::node* n = root.get(key);
    if (!n) return nullptr;
    const toml::table* t = n->as_table();
    if (!t) {
      Problem(n, key, "expected a table");
      return nullptr;
    }
    const std::set<std::string> ok(allowed.begin(), allowed.end());
    for (const auto& [k, v] : *t) {
      if (!ok.count(std::string(k.str())))
        Problem(&v, std::string(key) + "." + std::string(k.str()), "unknown key");
    }
    return t;
  }

  template <typename T>
  void Get(const toml::table* t, const std::string& section, const char* key, T* out) {
    if (!t) return;
    const toml::node* n = t->get(key);
    if (!n) return;
    if constexpr (std::is_same_v<T, std::string>) {
      if (auto v = n->value<std::string>())
        *out = *v;
      else
        Problem(n, section + "." + key, "expected a string");
    } else if constexpr (std::is_same_v<T, bool>) {
      if (auto v = n->value<bool>())
        *out = *v;
      else
        Problem(n, section + "." + key, "expected true or false");
    } else if constexpr (std::is_integral_v<T>) {
      if (auto v = n->value<int64_t>())
        *out = static_cast<T>(*v);
      else
        Problem(n, section + "." + key, "expected a whole number");
    } else {
      if (auto v = n->value<double>())
        *out = *v;
      else
        Problem(n, section + "." + key, "expected a number");
    }
  }

  void Driver(const toml::table* t, const std::string& section, drivers::Kind kind,
              std::string* out) {
    Get(t, section, "driver", out);
    if (Status s = drivers::CheckBackend(kind, *out); !s)
      Problem(t ? t->get("driver") : nullptr, section + ".driver", s.error());
  }

 private:
  std::string name_;
  std::vector<std::string>* p_;
};

uint16_t Hex16(const std::string& s, bool* ok) {
  try {
    size_t used = 0;
    const unsigned long v = std::stoul(s, &used, 16);
    *ok = used == s.size() && v <= 0xffff;
    return static_cast<uint16_t>(v);
  } catch (...) {
    *ok = false;
    return 0;
  }
}

}  // namespace

ConfigCheck CheckConfigText(const std::string& text, const std::string& name) {
  ConfigCheck c;
  Config& cfg = c.config;
  toml::table root;
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    c.problems.push_back(name + ":" + std::to_string(e.source().begin.line) + ": " +
                         std::string(e.description()));
    return c;
  }
  Reader r(name, &c.problems);
  const std::set<std::string> sections = {"daemon",      "adc",      "platform",
                                          "tmi",         "geometry", "sampler",
                                          "calibration", "stream",   "capture"};
  for (const auto& [k, v] : root) {
    if (!sections.count(std::string(k.str())))
      r.Problem(&v, std::string(k.str()), "unknown section");
  }
  const toml::table* d = r.Table(root, "daemon", {"state_dir", "log_level"});
  r.Get(d, "daemon", "state_dir", &cfg.state_dir);
  r.Get(d, "daemon", "log_level", &cfg.log_level);
  if (!std::set<std::string>{"trace", "debug", "info", "warn", "error"}.count(
          cfg.log_level)) {
    r.Problem(d ? d->get("log_level") : nullptr, "daemon.log_level",
              "expected trace, debug, info, warn or error");
  }

  const toml::table* a =
      r.Table(root, "adc",
              {"driver", "vid", "pid", "serial", "first_channel", "last_channel",
               "range_v", "rate_hz", "transfers", "transfer_ms", "channel_of", "nt_per_v",
               "capture", "sim_unplug_at_s", "sim_unplug_for_s"});
  r.Driver(a, "adc", drivers::Kind::kAdc, &cfg.adc_driver);
  std::string vid = "3063", pid = "2852";
  r.Get(a, "adc", "vid", &vid);
  r.Get(a, "adc", "pid", &pid);
  bool ok = true;
  cfg.adc.vid = Hex16(vid, &ok);
  if (!ok)
    r.Problem(a ? a->get("vid") : nullptr, "adc.vid",
              "expected 4 hex digits, as lsusb shows");
  cfg.adc.pid = Hex16(pid, &ok);
  if (!ok)
    r.Problem(a ? a->get("pid") : nullptr, "adc.pid",
              "expected 4 hex digits, as lsusb shows");
  r.Get(a, "adc", "serial", &cfg.adc.serial);
  r.Get(a, "adc", "first_channel", &cfg.adc.first_channel);
  r.Get(a, "adc", "last_channel", &cfg.adc.last_channel);
  r.Get(a, "adc", "range_v", &cfg.adc.range_v);
  r.Get(a, "adc", "rate_hz", &cfg.adc.rate_hz);
  r.Get(a, "adc", "transfers", &cfg.adc.transfers);
  r.Get(a, "adc", "transfer_ms", &cfg.adc.transfer_ms);
  r.Get(a, "adc", "capture", &cfg.replay_capture);
  r.Get(a, "adc", "sim_unplug_at_s", &cfg.sim_unplug_at_s);
  r.Get(a, "adc", "sim_unplug_for_s", &cfg.sim_unplug_for_s);
  std::string why;
  if (!cfg.adc.IsValid(&why)) r.Problem(a, "adc", why);
  if (cfg.adc_driver == "replay" && cfg.replay_capture.empty()) {
    r.Problem(a, "adc.capture", "driver replay needs the capture file to play");
  }
  cfg.rig.first_channel = cfg.adc.first_channel;
  cfg.rig.last_channel = cfg.adc.last_channel;
  cfg.rig.range_v = cfg.adc.range_v;
  cfg.rig.rate_hz = cfg.adc.rate_hz;
  if (a) {
    if (const toml::node* n = a->get("channel_of")) {
      const toml::array* arr = n->as_array();
      if (!arr || arr->size() != 12) {
        r.Problem(n, "adc.channel_of",
                  "expected 12 channel numbers (s1x, s1y, s1z, … s4z)");
      } else {
        for (size_t k = 0; k < 12; ++k)
          cfg.rig.channel_of[k] = static_cast<int>((*arr)[k].value_or<int64_t>(-1));
      }
    }
    if (const toml::node* n = a->get("nt_per_v")) {
      if (auto v = n->value<double>()) {
        cfg.rig.nt_per_v.fill(*v);
      } else if (const toml::array* arr = n->as_array(); arr && arr->size() == 16) {
        for (size_t k = 0; k < 16; ++k)
          cfg.rig.nt_per_v[k] = (*arr)[k].value_or<double>(0);
      } else {
        r.Problem(n, "adc.nt_per_v",
                  "expected a number, or 16 numbers (one per channel)");
      }
    }
  }

  const toml::table* g = r.Table(root, "geometry", {"layout", "baseline_m"});
  std::string layout = "planar-cross";
  r.Get(g, "geometry", "layout", &layout);
  if (layout != "planar-cross")
    r.Problem(g ? g->get("layout") : nullptr, "geometry.layout",
              "only planar-cross is supported");
  r.Get(g, "geometry", "baseline_m", &cfg.rig.baseline_m);
  cfg.calibration.baseline_m = cfg.rig.baseline_m;
  if (!cfg.rig.IsValid(&why)) r.Problem(a, "adc", why);

  const toml::table* p =
      r.Table(root, "platform",
              {"driver", "endpoint", "unit_id", "high_word_first", "units_per_degree",
               "timeout_ms", "retries", "tolerance_deg", "sim_silent_after_s"});
  r.Driver(p, "platform", drivers::Kind::kPlatform, &cfg.platform_driver);
  r.Get(p, "platform", "endpoint", &cfg.platform.endpoint);
  r.Get(p, "platform", "unit_id", &cfg.platform.map.unit_id);
  r.Get(p, "platform", "high_word_first", &cfg.platform.map.high_word_first);
  r.Get(p, "platform", "units_per_degree", &cfg.platform.map.units_per_degree);
  r.Get(p, "platform", "timeout_ms", &cfg.platform.response_timeout_ms);
  r.Get(p, "platform", "retries", &cfg.platform.retries);
  r.Get(p, "platform", "tolerance_deg", &cfg.platform.tolerance_deg);
  r.Get(p, "platform", "sim_silent_after_s", &cfg.sim_platform_silent_after_s);
  if (cfg.platform_driver == "modbus" && !cfg.platform.IsValid(&why))
    r.Problem(p, "platform", why);

  const toml::table* t =
      r.Table(root, "tmi",
              {"driver", "device", "baud", "parity", "format", "regex", "min_quality",
               "endpoint", "field_register", "float32", "sim_garbage"});
  r.Driver(t, "tmi", drivers::Kind::kTmi, &cfg.tmi_driver);
  r.Get(t, "tmi", "device", &cfg.tmi_serial.device);
  r.Get(t, "tmi", "baud", &cfg.tmi_serial.baud);
  std::string parity = "N", format = "gsm19";
  r.Get(t, "tmi", "parity", &parity);
  cfg.tmi_serial.parity = parity.empty() ? '?' : parity[0];
  r.Get(t, "tmi", "format", &format);
  if (format == "gsm19") {
    cfg.tmi_serial.parser.format = drivers::tmi::LineFormat::kGsm19;
  } else if (format == "g882") {
    cfg.tmi_serial.parser.format = drivers::tmi::LineFormat::kG882;
  } else if (format == "regex") {
    cfg.tmi_serial.parser.format = drivers::tmi::LineFormat::kRegex;
  } else {
    r.Problem(t ? t->get("format") : nullptr, "tmi.format",
              "expected gsm19, g882 or regex");
  }
  r.Get(t, "tmi", "regex", &cfg.tmi_serial.parser.regex);
  r.Get(t, "tmi", "min_quality", &cfg.tmi_serial.parser.min_quality);
  r.Get(t, "tmi", "endpoint", &cfg.tmi_modbus.endpoint);
  r.Get(t, "tmi", "field_register", &cfg.tmi_modbus.field_register);
  r.Get(t, "tmi", "float32", &cfg.tmi_modbus.float32);
  r.Get(t, "tmi", "sim_garbage", &cfg.sim_tmi_garbage);
  cfg.tmi_modbus.min_quality = cfg.tmi_serial.parser.min_quality;
  if (cfg.tmi_driver == "serial" && !cfg.tmi_serial.IsValid(&why))
    r.Problem(t, "tmi", why);
  if (cfg.tmi_driver == "modbus" && !cfg.tmi_modbus.IsValid(&why))
    r.Problem(t, "tmi", why);

  const toml::table* s = r.Table(
      root, "sampler",
      {"window_s", "still_sd_nT", "still_hold_s", "move_timeout_s", "max_retries"});
  r.Get(s, "sampler", "window_s", &cfg.window_s);
  r.Get(s, "sampler", "still_sd_nT", &cfg.still_sd_nT);
  r.Get(s, "sampler", "still_hold_s", &cfg.still_hold_s);
  r.Get(s, "sampler", "move_timeout_s", &cfg.move_timeout_s);
  r.Get(s, "sampler", "max_retries", &cfg.max_retries);
  if (!(cfg.window_s > 0 && cfg.still_sd_nT > 0 && cfg.move_timeout_s > 0 &&
        cfg.max_retries >= 0)) {
    r.Problem(s, "sampler",
              "window_s, still_sd_nT and move_timeout_s must be > 0, max_retries ≥ 0");
  }

  const toml::table* c2 =
      r.Table(root, "calibration", {"session", "plan", "method", "robust", "quality"});
  r.Get(c2, "calibration", "session", &cfg.session);
  r.Get(c2, "calibration", "plan", &cfg.plan);
  const bool random_plan =
      cfg.plan.rfind("random:", 0) == 0 && std::atoi(cfg.plan.c_str() + 7) >= 10;
  if (!random_plan &&
      !std::set<std::string>{"experiment", "paper", "sweeps"}.count(cfg.plan)) {
    r.Problem(c2 ? c2->get("plan") : nullptr, "calibration.plan",
              "expected experiment, paper, sweeps or random:N (N ≥ 10)");
  }
  std::string method = "artificial";
  r.Get(c2, "calibration", "method", &method);
  if (auto m = calib::ParseMethod(method)) {
    cfg.calibration.method = *m;
  } else {
    r.Problem(c2 ? c2->get("method") : nullptr, "calibration.method",
              "expected artificial, vector, two-step, first-order or single-sensor");
  }
  r.Get(c2, "calibration", "robust", &cfg.calibration.robust);
  if (c2) {
    if (const toml::table* q =
            r.Table(*c2, "quality",
                    {"max_tmi_rmse_nT", "max_tensor_rmse_nT_per_m", "min_coverage",
                     "max_condition", "max_nonorthogonality_deg", "max_misalignment_deg",
                     "min_scale", "max_scale", "max_bias_nT", "max_outlier_fraction"})) {
      calib::QualityGates& gq = cfg.calibration.gates;
      const std::string sec = "calibration.quality";
      r.Get(q, sec, "max_tmi_rmse_nT", &gq.max_tmi_rmse_nT);
      r.Get(q, sec, "max_tensor_rmse_nT_per_m", &gq.max_tensor_rmse_nT_per_m);
      r.Get(q, sec, "min_coverage", &gq.min_coverage);
      r.Get(q, sec, "max_condition", &gq.max_condition);
      r.Get(q, sec, "max_nonorthogonality_deg", &gq.max_nonorthogonality_deg);
      r.Get(q, sec, "max_misalignment_deg", &gq.max_misalignment_deg);
      r.Get(q, sec, "min_scale", &gq.min_scale);
      r.Get(q, sec, "max_scale", &gq.max_scale);
      r.Get(q, sec, "max_bias_nT", &gq.max_bias_nT);
      r.Get(q, sec, "max_outlier_fraction", &gq.max_outlier_fraction);
      if (!gq.IsValid(&why)) r.Problem(q, sec, why);
    }
  }

  const toml::table* st =
      r.Table(root, "stream",
              {"listen", "output_rate_hz", "client_queue", "file", "file_rotate_mb"});
  r.Get(st, "stream", "listen", &cfg.listen);
  r.Get(st, "stream", "output_rate_hz", &cfg.output_rate_hz);
  r.Get(st, "stream", "client_queue", &cfg.client_queue);
  r.Get(st, "stream", "file", &cfg.stream_file);
  r.Get(st, "stream", "file_rotate_mb", &cfg.stream_file_rotate_mb);
  const size_t colon = cfg.listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == cfg.listen.size()) {
    r.Problem(st ? st->get("listen") : nullptr, "stream.listen",
              "expected ADDRESS:PORT, e.g. 127.0.0.1:4850");
  }
  if (!(cfg.output_rate_hz > 0 && cfg.output_rate_hz <= cfg.adc.rate_hz) ||
      cfg.client_queue < 16) {
    r.Problem(st, "stream",
              "output_rate_hz must be within (0, adc.rate_hz] and client_queue ≥ 16");
  }

  const toml::table* cp = r.Table(root, "capture", {"enabled", "rotate_mb", "rotate_h"});
  r.Get(cp, "capture", "enabled", &cfg.capture);
  r.Get(cp, "capture", "rotate_mb", &cfg.capture_rotate_mb);
  r.Get(cp, "capture", "rotate_h", &cfg.capture_rotate_h);
  if (!(cfg.capture_rotate_mb > 0 && cfg.capture_rotate_h > 0)) {
    r.Problem(cp, "capture", "rotate_mb and rotate_h must be > 0");
  }
  return c;
}

ConfigCheck CheckConfig(const std::string& path) {
  Result<std::string> text = formats::ReadFile(path);
  if (!text) {
    ConfigCheck c;
    c.problems.push_back(text.error());
    return c;
  }
  return CheckConfigText(*text, path);
}

Result<Config> LoadConfig(const std::string& path) {
  ConfigCheck c = CheckConfig(path);
  if (!c.ok()) {
    std::string all;
    for (const std::string& p : c.problems) all += (all.empty() ? "" : "\n") + p;
    return Error(all);
  }
  return c.config;
}

}  // namespace tensorcal::daemon
