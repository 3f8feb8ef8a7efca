// The outputs of tensorcald beyond the TCP stream, one row each: the [section]
// its keys live in, its keys (declared once, over its own options struct), when
// it is enabled, what the config check adds, and the factory that opens it. The
// config (daemon/config.cc) reads every row's keys into Config::sinks, and the
// daemon opens every enabled row, in table order, as one more Sink of the
// fan-out; it knows no sink by name.
//
//   // in my_sink.cc, beside the sink:
//   SinkRow MySinkRow() {
//     return SinkRowOf<MySinkOptions>({
//         .name = "mine",              // STATUS outputs.mine, the log
//         .section = "mine",           // [mine] enabled = true, ...
//         .keys = MySinkKeys,          // std::vector<Key<MySinkOptions>>(prefix)
//         .enabled = [](const MySinkOptions& o) { return o.enabled; },
//         .open = OpenMySink,          // (options, SinkContext) -> the sink
//     });
//   }
//   // and one row in SinkRows() (sink_table.cc), or, from a test or a plugin
//   // linked in, RegisterSink(MySinkRow()) before the config is first read.
//
// docs/extending.md, "Adding an output sink", works one through; the common
// mistake is a key whose default differs from the options struct's initialiser
// (config_test compares them with config/tensorcal.toml).
#pragma once

#include <any>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "daemon/sink.h"
#include "formats/key_table.h"

namespace tensorcal::daemon {

// What a factory is given besides its own options: the daemon's facts that a
// sink derives from (no key of its own holds them).
struct SinkContext {
  std::string state_dir = {};    // [daemon] state_dir
  std::string config_path = {};  // the config file ("" : none, as in a text check)
  std::string rig_json = {};     // the rig (channel map, scales, geometry), as JSON
};

// Every row's options, by row name: the part of Config the sinks' keys fill.
// A copy of Config copies them (each is a plain options struct).
class SinkOptionsSet {
 public:
  // Every row's options at their defaults.
  static SinkOptionsSet Defaults();
  template <typename O>
  O& Get(std::string_view row) {
    return std::any_cast<O&>(by_row_.find(row)->second);
  }
  template <typename O>
  const O& Get(std::string_view row) const {
    return std::any_cast<const O&>(by_row_.find(row)->second);
  }
  const std::any& Of(std::string_view row) const { return by_row_.find(row)->second; }

 private:
  std::map<std::string, std::any, std::less<>> by_row_;
};

// One row, with its options type erased (SinkRowOf builds it from a typed one).
struct SinkRow {
  std::string name;     // the sink's name in STATUS and the log
  std::string section;  // the TOML table of its keys
  std::function<std::any()> defaults;
  // Its keys, named "<section>.<key>", bound into the set.
  std::function<std::vector<formats::Key<SinkOptionsSet>>()> keys;
  std::function<bool(const SinkOptionsSet&)> enabled;
  // What the config check finds wrong with enabled options ("" : nothing), and
  // the key the problem is reported at.
  std::function<std::string(const SinkOptionsSet&, const SinkContext&)> check;
  std::string check_key;
  std::function<Result<std::unique_ptr<Sink>>(const SinkOptionsSet&, const SinkContext&)>
      open;
};

// A row as a sink's file declares it, over its own options struct O (which
// holds its defaults in its initialisers).
template <typename O>
struct TypedSinkRow {
  std::string name = {}, section = {};
  // The keys of O, each named prefix + key ("mqtt." + "broker").
  std::vector<formats::Key<O>> (*keys)(const std::string& prefix) = nullptr;
  bool (*enabled)(const O&) = nullptr;
  Result<std::unique_ptr<Sink>> (*open)(const O&, const SinkContext&) = nullptr;
  // Optional: the config check of enabled options ("" : good), at check_key.
  std::string (*check)(const O&, const SinkContext&) = nullptr;
  std::string check_key = {};
};

template <typename O>
SinkRow SinkRowOf(TypedSinkRow<O> t) {
  const std::string name = t.name;
  SinkRow r;
  r.name = t.name;
  r.section = t.section;
  r.check_key = t.check_key;
  r.defaults = [] { return std::any(O{}); };
  r.keys = [name, keys = t.keys, prefix = t.section + "."] {
    return formats::LiftKeys<SinkOptionsSet>(
        keys(prefix), [name](auto& s) -> auto& { return s.template Get<O>(name); });
  };
  r.enabled = [name, f = t.enabled](const SinkOptionsSet& s) {
    return f(s.Get<O>(name));
  };
  r.check = [name, f = t.check](const SinkOptionsSet& s, const SinkContext& c) {
    return f ? f(s.Get<O>(name), c) : std::string();
  };
  r.open = [name, f = t.open](const SinkOptionsSet& s, const SinkContext& c) {
    return f(s.Get<O>(name), c);
  };
  return r;
}

// Every row, in the order the outputs are opened (and STATUS lists them): the
// built-in ones (sink_table.cc), then those registered.
const std::vector<SinkRow>& SinkRows();
// Adds a row after the built-in ones; false (and nothing added) when the table
// was already read, or a row of that name or section exists. Call it before the
// first config is read, e.g. from a static initialiser of the sink's file.
bool RegisterSink(SinkRow row);

}  // namespace tensorcal::daemon
