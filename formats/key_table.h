// One declaration per key of a TOML file (name, type, range, default, comment),
// from which come the reader, its problems with file:line and key, the
// defaults, the documented file's check and the key-by-key comparison of two
// settings. The daemon's config, the simulation scenarios and the quality
// gates all declare their keys this way.
//
//   const KeyTable<Gates> table({
//       Number<Gates>("quality.min_scale", [](auto& g) -> auto& { return g.min_scale; },
//                     0.5, {0, 1e9, true}, "cx, cy, cz"),
//   });
//   Gates g;                       // or table.ApplyDefaults(&g)
//   KeyReport report("gates.toml");
//   table.Read(root, &g, &report); // report.problems: "gates.toml:3: quality.x: …"
//
// A key absent from the file keeps the target's value, so ApplyDefaults first
// (or a target whose constructor does) is what makes the declared default the
// only one. The common mistake: a key declared here but also given a different
// default in a struct initialiser; KeyTable::Defaults() is what tests compare.
#pragma once

#include <toml++/toml.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "common/result.h"

namespace tensorcal::formats {

using KeyValue = std::variant<bool, int64_t, double, std::string, std::vector<int64_t>,
                              std::vector<double>, std::vector<std::string>>;

enum class KeyType { kBool, kInt, kNumber, kString, kIntList, kNumberList, kStringList };

// What a running program does with a key changed by a reload (the daemon's
// use; other tables leave the default).
enum class Reload {
  kLive,         // in effect at once
  kReopen,       // its device is reopened with it
  kNextSession,  // in effect from the next calibration session
  kRestart,      // only a restart applies it
};

// The allowed values of a number, or of each element of a list.
struct KeyRange {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;  // min itself is outside (> rather than ≥)
};

// Everything about a key except how it reaches its target.
struct KeySpec {
  std::string name;  // "adc.rate_hz": the tables' names, dot, the key
  KeyType type = KeyType::kNumber;
  KeyValue def;                      // the default
  KeyRange range;                    // kInt, kNumber and list elements
  size_t count = 0;                  // lists: elements (kNumberList: or one for all)
  std::vector<std::string> choices;  // kString: the allowed values (empty: any)
  std::string comment;               // one line for the documentation
  Reload reload = Reload::kRestart;
  // A further check of a well-typed value: "" when good, else what is wrong.
  std::function<std::string(const KeyValue&)> check;
};

// The value of n for spec, or what is wrong with it ("expected …").
std::variant<KeyValue, std::string> ParseKeyValue(const KeySpec& spec,
                                                  const toml::node& n);
// The value as a TOML literal: true, 12, 0.5, "usb", [0, 1].
std::string FormatKeyValue(const KeyValue& v);

// Parses a whole TOML text; a syntax error is "name:line: what". Every
// key-table file (the daemon's config, scenarios, gates) starts here.
Result<toml::table> ParseToml(const std::string& text, const std::string& name);
// The key's name within its table ("rate_hz") and the table's ("adc").
std::string KeyLeaf(const std::string& name);
std::string KeySection(const std::string& name);

// Problems found while reading one file, each with its line and key.
class KeyReport {
 public:
  explicit KeyReport(std::string file) : file_(std::move(file)) {}
  // Records where a key or table was in the file.
  void Saw(const std::string& key, int line) { lines_[key] = line; }
  // The line of key, else of its nearest table that is in the file (0: none).
  int LineOf(const std::string& key) const;
  // "file:line: key: what", at the line of key (or of its table).
  void Problem(const std::string& key, const std::string& what);
  void ProblemAt(int line, const std::string& key, const std::string& what);
  bool Has(const std::string& key) const { return lines_.count(key) > 0; }
  const std::vector<std::string>& problems() const { return problems_; }
  std::vector<std::string>& problems() { return problems_; }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
  std::map<std::string, int> lines_;
  std::vector<std::string> problems_;
};

// Reads root: every table and key must be declared (or under one of the
// `free` names, which the caller reads itself); values are type and range
// checked. `apply(spec_index, value)` receives each good value.
void ReadKeys(const std::vector<const KeySpec*>& specs,
              const std::vector<std::string>& free, const toml::table& root,
              KeyReport* report,
              const std::function<void(size_t, const KeyValue&)>& apply);

// A key bound to a field of T.
template <typename T>
struct Key {
  KeySpec spec;
  std::function<KeyValue(const T&)> get;
  std::function<void(T*, const KeyValue&)> set;
};

template <typename T>
class KeyTable {
 public:
  explicit KeyTable(std::vector<Key<T>> keys, std::vector<std::string> free = {})
      : keys_(std::move(keys)), free_(std::move(free)) {}

  void ApplyDefaults(T* t) const {
    for (const Key<T>& k : keys_) k.set(t, k.spec.def);
  }
  T Defaults() const {
    T t;
    ApplyDefaults(&t);
    return t;
  }
  // Reads the keys root holds into *t; the others keep their value.
  void Read(const toml::table& root, T* t, KeyReport* report) const {
    std::vector<const KeySpec*> specs;
    for (const Key<T>& k : keys_) specs.push_back(&k.spec);
    ReadKeys(specs, free_, root, report,
             [&](size_t i, const KeyValue& v) { keys_[i].set(t, v); });
  }
  const std::vector<Key<T>>& keys() const { return keys_; }
  const Key<T>* Find(const std::string& name) const {
    for (const Key<T>& k : keys_)
      if (k.spec.name == name) return &k;
    return nullptr;
  }

 private:
  std::vector<Key<T>> keys_;
  std::vector<std::string> free_;
};

// Builders for the common cases. `field` is a generic lambda returning a
// reference to the member: [](auto& c) -> auto& { return c.adc.rate_hz; }.
// Whole numbers are bounded by the member's type too, so a value never wraps.
template <typename T, typename F>
Key<T> Integer(std::string name, F field, int64_t def, KeyRange range,
               std::string comment, Reload reload = Reload::kRestart) {
  using V = std::remove_reference_t<decltype(field(std::declval<T&>()))>;
  range.min = std::max(range.min, static_cast<double>(std::numeric_limits<V>::min()));
  range.max = std::min(range.max, static_cast<double>(std::numeric_limits<V>::max()));
  KeySpec s{std::move(name),    KeyType::kInt, def, range, 0, {},
            std::move(comment), reload,        {}};
  return {std::move(s),
          [field](const T& t) { return KeyValue(static_cast<int64_t>(field(t))); },
          [field](T* t, const KeyValue& v) {
            field(*t) = static_cast<V>(std::get<int64_t>(v));
          }};
}

template <typename T, typename F>
Key<T> Number(std::string name, F field, double def, KeyRange range, std::string comment,
              Reload reload = Reload::kRestart) {
  KeySpec s{std::move(name),    KeyType::kNumber, def, range, 0, {},
            std::move(comment), reload,           {}};
  return {std::move(s),
          [field](const T& t) { return KeyValue(static_cast<double>(field(t))); },
          [field](T* t, const KeyValue& v) { field(*t) = std::get<double>(v); }};
}

template <typename T, typename F>
Key<T> Boolean(std::string name, F field, bool def, std::string comment,
               Reload reload = Reload::kRestart) {
  KeySpec s{std::move(name),    KeyType::kBool, def, {}, 0, {},
            std::move(comment), reload,         {}};
  return {std::move(s),
          [field](const T& t) { return KeyValue(static_cast<bool>(field(t))); },
          [field](T* t, const KeyValue& v) { field(*t) = std::get<bool>(v); }};
}

// A string, optionally one of `choices`.
template <typename T, typename F>
Key<T> Text(std::string name, F field, std::string def, std::vector<std::string> choices,
            std::string comment, Reload reload = Reload::kRestart) {
  KeySpec s{std::move(name),    KeyType::kString,   std::move(def), {}, 0,
            std::move(choices), std::move(comment), reload,         {}};
  return {std::move(s), [field](const T& t) { return KeyValue(std::string(field(t))); },
          [field](T* t, const KeyValue& v) { field(*t) = std::get<std::string>(v); }};
}

// A list of strings of any length (a check of its own goes in spec.check).
template <typename T, typename F>
Key<T> TextList(std::string name, F field, std::vector<std::string> def,
                std::string comment, Reload reload = Reload::kRestart) {
  KeySpec s{std::move(name),
            KeyType::kStringList,
            std::move(def),
            {},
            0,
            {},
            std::move(comment),
            reload,
            {}};
  return {std::move(s), [field](const T& t) { return KeyValue(field(t)); },
          [field](T* t, const KeyValue& v) {
            field(*t) = std::get<std::vector<std::string>>(v);
          }};
}

// A string naming one of a fixed set of values of another type (an enum, a
// char): names[i] is values[i]. The one mapping from text to value.
template <typename T, typename F, typename V>
Key<T> Choice(std::string name, F field, std::vector<std::pair<std::string, V>> map,
              std::string def, std::string comment, Reload reload = Reload::kRestart) {
  std::vector<std::string> names;
  for (const auto& [n, v] : map) names.push_back(n);
  KeySpec s{std::move(name),  KeyType::kString,   std::move(def), {}, 0,
            std::move(names), std::move(comment), reload,         {}};
  return {std::move(s),
          [field, map](const T& t) {
            for (const auto& [n, v] : map)
              if (v == field(t)) return KeyValue(n);
            return KeyValue(std::string("?"));
          },
          [field, map](T* t, const KeyValue& v) {
            for (const auto& [n, val] : map)
              if (n == std::get<std::string>(v)) field(*t) = val;
          }};
}

// A component's keys, declared over its own options struct O, bound into a
// larger target T through `part`, a generic lambda from T to its O: how a
// component exports its keys once and every file that holds them reuses them.
//
//   std::vector<Key<Rig>> keys = LiftKeys<Rig>(
//       GpsdKeys("gnss."), [](auto& rig) -> auto& { return rig.gpsd; });
template <typename T, typename O, typename P>
std::vector<Key<T>> LiftKeys(std::vector<Key<O>> keys, P part) {
  std::vector<Key<T>> out;
  for (Key<O>& k : keys) {
    out.push_back(
        {std::move(k.spec),
         [get = std::move(k.get), part](const T& t) { return get(part(t)); },
         [set = std::move(k.set), part](T* t, const KeyValue& v) { set(&part(*t), v); }});
  }
  return out;
}

}  // namespace tensorcal::formats
