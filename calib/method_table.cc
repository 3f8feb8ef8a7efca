// The methods' table, and the reference vectors it names.
#include "calib/method_table.h"

#include <cstdio>
#include <cstdlib>
#include <vector>

#include "calib/methods/methods.h"
#include "calib/model.h"

namespace tensorcal::calib {
namespace {

using enum ReferenceSource;
using enum TemperatureFit;

// The default method first: `compare` lists the methods in this order. constexpr:
// initialised before any RegisterMethod runs, whatever the order of the files.
constexpr MethodRow kBuiltIn[] = {
    {Method::kJoint, "joint", 10,
     "the 48 parameters with the site gradient and each sensor's noise, by maximum "
     "likelihood from artificial's solution",
     "artificial-reference", "artificial reference", kMeanOfSensors, kCoefficientsOnly,
     &methods::Joint},
    {Method::kArtificial, "artificial", 10,
     "an artificial reference sensor by its scalar (TMI) fit, then every sensor's 12 "
     "parameters against it (the paper's method)",
     "artificial-reference", "artificial reference", kArtificialSensor, kAllParameters,
     &methods::Artificial},
    {Method::kVector, "vector", 5,
     "every sensor's 12 parameters against the platform's vector reference", "platform",
     "platform vector reference", kPlatformVector, kNone, &methods::Vector},
    {Method::kTwoStep, "two-step", 10,
     "each sensor by its scalar fit against the mean TMI, then its rotation onto the "
     "reference (Yin et al.)",
     "artificial-reference", "artificial reference", kArtificialSensor, kNone,
     &methods::TwoStep},
    {Method::kFirstOrder, "first-order", 10,
     "each sensor by a scalar fit linearised to first order (Zhang et al.), then its "
     "rotation onto the reference",
     "artificial-reference", "artificial reference", kArtificialSensor, kNone,
     &methods::FirstOrder},
    {Method::kSingleSensor, "single-sensor", 10,
     "sensor 1 by its scalar fit, then the others' 12 parameters against it (Pang et "
     "al.)",
     "sensor-1", "sensor 1 (calibrated)", kSensor1, kNone, &methods::SingleSensor},
};

// Written only before main (RegisterMethod), read-only after.
std::vector<MethodRow>& Table() {
  static std::vector<MethodRow> rows(std::begin(kBuiltIn), std::end(kBuiltIn));
  return rows;
}

}  // namespace

std::span<const MethodRow> Methods() { return Table(); }

const MethodRow& RowOf(Method m) {
  for (const MethodRow& r : Table())
    if (r.method == m) return r;
  return Table()[0];  // unreachable: every Method has its row (a test checks)
}

Method RegisterMethod(MethodRow row) {
  std::vector<MethodRow>& rows = Table();
  for (const MethodRow& r : rows) {
    if (r.name == row.name) {
      std::fprintf(stderr, "calib::RegisterMethod: method %.*s registered twice\n",
                   int(row.name.size()), row.name.data());
      std::abort();
    }
  }
  int next = 0;
  for (const MethodRow& r : rows) next = std::max(next, static_cast<int>(r.method) + 1);
  row.method = static_cast<Method>(next);
  rows.push_back(row);
  return row.method;
}

std::string MethodNames(std::string_view sep) {
  std::string s;
  for (const MethodRow& r : Table()) (s += s.empty() ? "" : sep) += r.name;
  return s;
}

std::string_view MethodName(Method m) { return RowOf(m).name; }

std::optional<Method> ParseMethod(std::string_view name) {
  for (const MethodRow& r : Table()) {
    if (r.name == name) return r.method;
  }
  return std::nullopt;
}

int MinPostures(Method m) { return RowOf(m).min_postures; }

std::vector<Method> AllMethods() {
  std::vector<Method> all;
  for (const MethodRow& r : Table()) all.push_back(r.method);
  return all;
}

ReferenceVectors::ReferenceVectors(const Calibration& c)
    : source_(RowOf(c.method).reference) {
  if (source_ == ReferenceSource::kArtificialSensor && c.reference) {
    m0_ = CorrectionMatrix(c.reference->params);
    i0_ = c.reference->params.i;
  }
}

Vec3 ReferenceVectors::operator()(const Posture& p,
                                  const PostureVectors& calibrated) const {
  const PostureVectors& b = calibrated;
  if (m0_) return *m0_ * (CentreReading(p) - i0_);
  if (source_ == ReferenceSource::kPlatformVector && p.ref) return *p.ref;
  if (source_ == ReferenceSource::kSensor1) return b[0];
  return (b[0] + b[1] + b[2] + b[3]) / 4.0;
}

}  // namespace tensorcal::calib
