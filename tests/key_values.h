// Another value for a configuration key, for the tests that change every key of
// a key table one at a time (config_test's diff, reload_test's SIGHUP).
#pragma once

#include <utility>
#include <variant>

#include "formats/key_table.h"

namespace tensorcal::testing {

// `now` changed by a small step that keeps its type and, where it can, its
// range: a flag flipped, a number one up (or down at the maximum), a number
// doubled (or halved and nudged when it is 0 or doubling leaves the range),
// the next choice or a suffix for a string, a list reordered or extended.
inline formats::KeyValue Nudged(const formats::KeySpec& spec, formats::KeyValue v) {
  if (auto* b = std::get_if<bool>(&v)) {
    *b = !*b;
  } else if (auto* i = std::get_if<int64_t>(&v)) {
    *i = *i + 1 <= spec.range.max ? *i + 1 : *i - 1;
  } else if (auto* d = std::get_if<double>(&v)) {
    *d = *d * 2 <= spec.range.max && *d != 0 ? *d * 2 : *d / 2 + 0.1;
  } else if (auto* s = std::get_if<std::string>(&v)) {
    *s = spec.choices.size() > 1 ? spec.choices[spec.choices[0] == *s ? 1 : 0] : *s + "x";
  } else if (auto* l = std::get_if<std::vector<int64_t>>(&v)) {
    std::swap((*l)[0], (*l)[1]);
  } else if (auto* n = std::get_if<std::vector<double>>(&v)) {
    (*n)[0] = (*n)[0] * 2 + 1;  // a default of 0 changes too
  } else if (auto* t = std::get_if<std::vector<std::string>>(&v)) {
    t->push_back("earlier");
  }
  return v;
}

}  // namespace tensorcal::testing
