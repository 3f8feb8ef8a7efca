// Key tables: reading and checking TOML values against their declarations.
#include "formats/key_table.h"

#include <cmath>
#include <cstdio>
#include <set>

namespace tensorcal::formats {
namespace {

std::string Num(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15)
    return std::to_string(static_cast<int64_t>(v));
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

// "expected a number ≥ 0", "… in 1..100000", "… > 0".
std::string RangeText(const KeyRange& r) {
  const bool lo = std::isfinite(r.min), hi = std::isfinite(r.max);
  if (lo && hi && !r.min_open) return " in " + Num(r.min) + ".." + Num(r.max);
  std::string s;
  if (lo) s += (r.min_open ? " > " : " ≥ ") + Num(r.min);
  if (hi) s += std::string(lo ? " and" : "") + " ≤ " + Num(r.max);
  return s;
}

bool InRange(const KeyRange& r, double v) {
  if (!std::isfinite(v)) return false;
  if (r.min_open ? !(v > r.min) : !(v >= r.min)) return false;
  return v <= r.max;
}

std::string OneOf(const std::vector<std::string>& c) {
  std::string s;
  for (size_t k = 0; k < c.size(); ++k)
    s += (k == 0 ? "" : k + 1 == c.size() ? " or " : ", ") + c[k];
  return s;
}

std::variant<double, std::string> ParseNumber(const KeySpec& s, const toml::node& n) {
  if (!n.is_integer() && !n.is_floating_point()) return std::string("expected a number");
  const double v = *n.value<double>();
  if (!InRange(s.range, v)) return "expected a number" + RangeText(s.range);
  return v;
}

std::variant<int64_t, std::string> ParseInteger(const KeySpec& s, const toml::node& n) {
  if (!n.is_integer()) return std::string("expected a whole number");
  const int64_t v = *n.value<int64_t>();
  if (!InRange(s.range, static_cast<double>(v)))
    return "expected a whole number" + RangeText(s.range);
  return v;
}

// A list of `count` elements, each read by `one`; kNumberList also takes one number.
template <typename E, typename F>
std::variant<KeyValue, std::string> ParseList(const KeySpec& s, const toml::node& n,
                                              F one, const char* what) {
  std::vector<E> out;
  const toml::array* a = n.as_array();
  if (!a) {
    if (s.type == KeyType::kNumberList) {
      auto v = one(s, n);
      if (const std::string* e = std::get_if<std::string>(&v)) return *e;
      return KeyValue(std::vector<E>{std::get<E>(v)});
    }
    return "expected " + std::to_string(s.count) + " " + what;
  }
  if (s.count && a->size() != s.count)
    return "expected " + std::to_string(s.count) + " " + what + ", not " +
           std::to_string(a->size());
  for (const toml::node& e : *a) {
    auto v = one(s, e);
    if (const std::string* err = std::get_if<std::string>(&v))
      return "element " + std::to_string(out.size() + 1) + ": " + *err;
    out.push_back(std::get<E>(v));
  }
  return KeyValue(std::move(out));
}

}  // namespace

std::variant<KeyValue, std::string> ParseKeyValue(const KeySpec& s, const toml::node& n) {
  std::variant<KeyValue, std::string> r = std::string();
  switch (s.type) {
    case KeyType::kBool:
      if (!n.is_boolean()) return std::string("expected true or false");
      r = KeyValue(*n.value<bool>());
      break;
    case KeyType::kInt: {
      auto v = ParseInteger(s, n);
      if (auto* e = std::get_if<std::string>(&v)) return *e;
      r = KeyValue(std::get<int64_t>(v));
      break;
    }
    case KeyType::kNumber: {
      auto v = ParseNumber(s, n);
      if (auto* e = std::get_if<std::string>(&v)) return *e;
      r = KeyValue(std::get<double>(v));
      break;
    }
    case KeyType::kString:
      if (!n.is_string()) return std::string("expected a string");
      if (!s.choices.empty() && !std::set<std::string>(s.choices.begin(), s.choices.end())
                                     .count(*n.value<std::string>()))
        return "expected " + OneOf(s.choices);
      r = KeyValue(*n.value<std::string>());
      break;
    case KeyType::kIntList:
      r = ParseList<int64_t>(s, n, ParseInteger, "whole numbers");
      break;
    case KeyType::kNumberList:
      r = ParseList<double>(s, n, ParseNumber, "numbers");
      break;
    case KeyType::kStringList: {
      const toml::array* a = n.as_array();
      if (!a) return std::string("expected a list of strings, e.g. [\"a\", \"b\"]");
      std::vector<std::string> out;
      for (const toml::node& e : *a) {
        if (!e.is_string())
          return "element " + std::to_string(out.size() + 1) + ": expected a string";
        out.push_back(*e.value<std::string>());
      }
      r = KeyValue(std::move(out));
      break;
    }
  }
  if (const KeyValue* v = std::get_if<KeyValue>(&r); v && s.check) {
    if (std::string why = s.check(*v); !why.empty()) return why;
  }
  return r;
}

namespace {

template <typename E>
std::string ListText(const std::vector<E>& l) {
  std::string s = "[";
  for (size_t k = 0; k < l.size(); ++k)
    s += (k ? ", " : "") + Num(static_cast<double>(l[k]));
  return s + "]";
}

struct Literal {
  std::string operator()(bool b) const { return b ? "true" : "false"; }
  std::string operator()(int64_t i) const { return std::to_string(i); }
  std::string operator()(double d) const { return Num(d); }
  std::string operator()(const std::string& s) const { return "\"" + s + "\""; }
  std::string operator()(const std::vector<int64_t>& l) const { return ListText(l); }
  std::string operator()(const std::vector<double>& l) const {
    return l.size() == 1 ? Num(l[0]) : ListText(l);
  }
  std::string operator()(const std::vector<std::string>& l) const {
    std::string s = "[";
    for (size_t k = 0; k < l.size(); ++k) s += (k ? ", " : "") + (*this)(l[k]);
    return s + "]";
  }
};

}  // namespace

std::string FormatKeyValue(const KeyValue& v) { return std::visit(Literal(), v); }

std::string KeyLeaf(const std::string& name) {
  const size_t dot = name.rfind('.');
  return dot == std::string::npos ? name : name.substr(dot + 1);
}

std::string KeySection(const std::string& name) {
  const size_t dot = name.rfind('.');
  return dot == std::string::npos ? "" : name.substr(0, dot);
}

int KeyReport::LineOf(const std::string& key) const {
  for (std::string k = key; !k.empty(); k = KeySection(k)) {
    if (auto it = lines_.find(k); it != lines_.end()) return it->second;
  }
  return 0;
}

void KeyReport::Problem(const std::string& key, const std::string& what) {
  ProblemAt(LineOf(key), key, what);
}

void KeyReport::ProblemAt(int line, const std::string& key, const std::string& what) {
  problems_.push_back(file_ + (line ? ":" + std::to_string(line) : "") + ": " + key +
                      ": " + what);
}

namespace {

struct Walk {
  std::map<std::string, size_t> keys;  // name → spec index
  std::set<std::string> tables;        // every table a key lives in
  std::set<std::string> free;
  KeyReport* report;
  const std::vector<const KeySpec*>* specs;
  const std::function<void(size_t, const KeyValue&)>* apply;

  bool IsFree(const std::string& path) const {
    for (std::string p = path; !p.empty(); p = KeySection(p))
      if (free.count(p)) return true;
    return false;
  }

  void Table(const toml::table& t, const std::string& prefix) {
    for (const auto& [k, v] : t) {
      const std::string path =
          prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      const int line = static_cast<int>(v.source().begin.line);
      report->Saw(path, line);
      if (IsFree(path)) continue;
      if (auto it = keys.find(path); it != keys.end()) {
        auto r = ParseKeyValue(*(*specs)[it->second], v);
        if (const std::string* e = std::get_if<std::string>(&r)) {
          report->ProblemAt(line, path, *e);
        } else {
          (*apply)(it->second, std::get<KeyValue>(r));
        }
      } else if (tables.count(path)) {
        if (const toml::table* sub = v.as_table()) {
          Table(*sub, path);
        } else {
          report->ProblemAt(line, path, "expected a table");
        }
      } else {
        report->ProblemAt(
            line, path,
            prefix.empty() && v.is_table() ? "unknown section" : "unknown key");
      }
    }
  }
};

}  // namespace

void ReadKeys(const std::vector<const KeySpec*>& specs,
              const std::vector<std::string>& free, const toml::table& root,
              KeyReport* report,
              const std::function<void(size_t, const KeyValue&)>& apply) {
  Walk w;
  for (size_t i = 0; i < specs.size(); ++i) {
    w.keys[specs[i]->name] = i;
    for (std::string s = KeySection(specs[i]->name); !s.empty(); s = KeySection(s))
      w.tables.insert(s);
  }
  w.free.insert(free.begin(), free.end());
  for (const std::string& f : free)
    for (std::string s = KeySection(f); !s.empty(); s = KeySection(s)) w.tables.insert(s);
  w.report = report;
  w.specs = &specs;
  w.apply = &apply;
  w.Table(root, "");
}

Result<toml::table> ParseToml(const std::string& text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    return Error(name + ":" + std::to_string(e.source().begin.line) + ": " +
                 std::string(e.description()));
  }
}

}  // namespace tensorcal::formats
