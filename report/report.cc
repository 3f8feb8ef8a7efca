// The calibration report: one self-contained HTML file.
#include "report/report.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "calib/calibrate.h"
#include "calib/method_table.h"
#include "calib/tensor.h"
#include "formats/atomic_file.h"
#include "formats/html_text.h"
#include "report/gnuplot.h"

namespace tensorcal::report {
namespace {

using calib::kDeg;
using calib::kSensors;
using calib::Vec3;

using formats::HtmlEscape;

std::string F(const char* fmt, double v) {
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

// Runs gnuplot on a script and returns the SVG it writes to stdout, without its
// XML prologue (the SVG is inlined into the page).
Result<std::string> Gnuplot(const std::string& body, const ReportOptions& opt) {
  std::ostringstream s;
  s << "set terminal svg size " << opt.plot_width << "," << opt.plot_height
    << " dynamic enhanced font 'DejaVu Sans,11' background rgb 'white'\n"
    << "set output\nset grid lc rgb '#dddddd'\nset border lc rgb '#444444'\n"
    << "set key outside right top box lc rgb '#cccccc'\n"
    << body;
  Result<std::string> svg = RunGnuplot(s.str(), opt.gnuplot);
  if (!svg) return svg;
  const size_t at = svg->find("<svg");
  if (at == std::string::npos) return Error("report: gnuplot wrote no SVG");
  return svg->substr(at);
}

// A gnuplot datablock named $name with one row per posture.
class Block {
 public:
  explicit Block(std::string name) : name_(std::move(name)) {
    out_ << "$" << name_ << " << EOD\n";
  }
  Block& Row(const std::vector<double>& v) {
    for (size_t j = 0; j < v.size(); ++j) {
      if (std::isfinite(v[j])) {
        out_ << (j ? " " : "") << F("%.6g", v[j]);
      } else {
        out_ << (j ? " " : "") << "NaN";
      }
    }
    out_ << "\n";
    return *this;
  }
  std::string str() const { return out_.str() + "EOD\n"; }

 private:
  std::string name_;
  std::ostringstream out_;
};

struct Series {
  std::vector<int> ids;
  std::vector<double> tmi, time;
  std::vector<calib::PostureVectors> raw, cal;
  // With a temperature model: each posture's mean temperature (NaN: none) and
  // the calibration applied without its compensation (as if at T₀).
  std::vector<double> temp;
  std::vector<calib::PostureVectors> uncompensated;
  std::vector<Vec3> ref;
  std::vector<bool> outlier;
};

Series Compute(const ReportInputs& in) {
  const calib::Calibration& c = in.calibration.cal;
  const calib::Corrector correct(c);
  const calib::ReferenceVectors reference(c);
  Series s;
  for (const calib::Posture& p : in.postures) {
    s.ids.push_back(p.id);
    s.tmi.push_back(p.tmi);
    s.time.push_back(p.time_s);
    s.raw.push_back(p.raw);
    const calib::PostureVectors b = correct(p);
    s.cal.push_back(b);
    s.ref.push_back(reference(p, b));
    s.outlier.push_back(std::find(c.outliers.begin(), c.outliers.end(), p.id) !=
                        c.outliers.end());
    if (!c.temperature) continue;
    s.temp.push_back(p.temp_c ? *p.temp_c : NAN);
    s.uncompensated.push_back(correct(p.raw));
  }
  return s;
}

std::string ReferenceName(const calib::Calibration& c) {
  return std::string(calib::RowOf(c.method).reference_name);
}

const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c",
                          "#9467bd", "#ff7f0e", "#8c564b"};

std::string ParamCell(int j, double v, const std::optional<double>& sd) {
  const bool angle = calib::IsAngleParam(j);
  const double u = angle ? 1 / kDeg : 1;
  const char* fmt = angle ? "%.4f" : (j < 6 ? "%.6f" : "%.2f");
  std::string s = F(fmt, v * u);
  if (sd) s += " ± " + F("%.2g", *sd * u);
  return s;
}

// The joint method's site gradient (in L, ± σ) and each sensor's noise level.
std::string SiteSection(const calib::Calibration& c) {
  const calib::SiteGradient& s = *c.site;
  std::ostringstream h;
  h << "<h2 id=\"site\">Site gradient and sensor noise</h2>\n<p>";
  if (s.estimated) {
    h << "The site gradient in the level frame L (x north, y east, z down), "
         "estimated with the sensors, nT/m ± one standard deviation; the largest "
         "correlation with a sensor parameter is "
      << F("%.3f", s.max_correlation) << " (" << HtmlEscape(s.confounded) << ").";
  } else {
    h << "No platform angles: the site gradient was held at zero. The residuals of "
         "opposite sensors show "
      << F("%.1f", s.unmodelled_nT_per_m) << " nT/m (" << F("%.1f", s.unmodelled_z)
      << " standard errors; above 4 is a finding).";
  }
  h << "</p>\n<table id=\"gradient\"><tr><th class=\"l\">nT/m</th><th>∂/∂x</th>"
       "<th>∂/∂y</th><th>∂/∂z</th></tr>\n";
  const char* rows[] = {"Bx", "By", "Bz"};
  for (int r = 0; r < 3; ++r) {
    h << "<tr><td class=\"l\">" << rows[r] << "</td>";
    for (int k = 0; k < 3; ++k) {
      h << "<td>" << F("%.2f", s.g_L(r, k));
      if (s.stddev) h << " ± " << F("%.2g", (*s.stddev)(r, k));
      h << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n<table id=\"noise\"><tr><th class=\"l\"></th>";
  for (int n = 1; n <= kSensors; ++n) h << "<th>sensor " << n << "</th>";
  h << "</tr>\n<tr><td class=\"l\">noise per axis, raw (nT): the joint fit's "
       "weights</td>";
  for (const calib::SensorCalibration& sc : c.sensors) {
    h << "<td>" << (sc.noise_nT ? F("%.3f", *sc.noise_nT) : std::string("–")) << "</td>";
  }
  h << "</tr></table>\n";
  return h.str();
}

const char* SourceWords(calib::TemperatureModel::Source s) {
  switch (s) {
    case calib::TemperatureModel::Source::kFitted:
      return "fitted with the other parameters";
    case calib::TemperatureModel::Source::kLab:
      return "held at the lab characterisation's (--temperature-model)";
    case calib::TemperatureModel::Source::kHeldZero:
      return "held at zero";
  }
  return "?";
}

// The temperature model: its coefficients ± σ, and the TMI error of the
// postures used against their temperature, with and without the compensation.
std::string TemperatureSection(const calib::Calibration& c, const ReportInputs& in,
                               const std::vector<bool>& outlier) {
  const calib::TemperatureModel& m = *c.temperature;
  std::ostringstream h;
  h << "<h2 id=\"temperature\">Temperature</h2>\n<p>Reference temperature T₀ "
    << F("%.1f", m.t0_C) << " °C; the postures span " << F("%.1f", m.min_C) << " to "
    << F("%.1f", m.max_C) << " °C. The coefficients were " << SourceWords(m.source)
    << (m.why.empty() ? "." : ": " + HtmlEscape(m.why) + ".") << "</p>\n";
  h << "<table id=\"temperature-coefficients\"><tr><th class=\"l\"></th>";
  for (int n = 1; n <= kSensors; ++n) h << "<th>sensor " << n << "</th>";
  h << "</tr>\n";
  const char* names[] = {"k_cx (ppm/°C)", "k_cy (ppm/°C)", "k_cz (ppm/°C)",
                         "k_ix (nT/°C)",  "k_iy (nT/°C)",  "k_iz (nT/°C)"};
  for (int j = 0; j < 6; ++j) {
    h << "<tr><td class=\"l\">" << names[j] << "</td>";
    for (const calib::SensorCalibration& sc : c.sensors) {
      const calib::TemperatureCoeffs& t = sc.params.temp;
      const double u = j < 3 ? 1e6 : 1;
      const double v = j < 3 ? t.scale_per_C[j] : t.bias_nT_per_C[j - 3];
      h << "<td>" << F(j < 3 ? "%.2f" : "%.3f", v * u);
      if (sc.temp_stddev) h << " ± " << F("%.2g", (*sc.temp_stddev)[j] * u);
      h << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n";
  // Five bins of the postures' mean temperature: RMS over sensors of ‖b̂‖ − TMI.
  constexpr int kBins = 5;
  const double width = std::max(m.max_C - m.min_C, 1e-9) / kBins;
  std::array<double, kBins> before{}, after{};
  std::array<int, kBins> count{};
  const calib::Corrector correct(c);
  for (size_t k = 0; k < in.postures.size(); ++k) {
    const calib::Posture& p = in.postures[k];
    if (outlier[k] || !p.temp_c) continue;
    const int b = std::clamp(int((*p.temp_c - m.min_C) / width), 0, kBins - 1);
    const calib::PostureVectors raw = correct(p.raw), comp = correct(p);
    for (int n = 0; n < kSensors; ++n) {
      before[b] += std::pow(raw[n].norm() - p.tmi, 2) / kSensors;
      after[b] += std::pow(comp[n].norm() - p.tmi, 2) / kSensors;
    }
    ++count[b];
  }
  h << "<table id=\"temperature-tmi\"><tr><th class=\"l\">temperature (°C)</th>"
       "<th>postures</th><th>TMI RMSE without compensation (nT)</th>"
       "<th>with (nT)</th></tr>\n";
  for (int b = 0; b < kBins; ++b) {
    if (!count[b]) continue;
    h << "<tr><td class=\"l\">" << F("%.1f", m.min_C + b * width) << " – "
      << F("%.1f", m.min_C + (b + 1) * width) << "</td><td>" << count[b] << "</td><td>"
      << F("%.3f", std::sqrt(before[b] / count[b])) << "</td><td>"
      << F("%.3f", std::sqrt(after[b] / count[b])) << "</td></tr>\n";
  }
  h << "</table>\n<p>Without compensation: this calibration applied as if every head "
       "were at T₀. RMS over the four sensors, on the postures the fit used; the last "
       "plot shows each posture's error against its temperature.</p>\n";
  return h.str();
}

}  // namespace

Status CheckMatch(const ReportInputs& in) {
  const formats::CalibrationFile& f = in.calibration;
  if (!f.input_digest.empty() && !in.postures_digest.empty() &&
      f.input_digest != in.postures_digest) {
    return Error(in.postures_name + " does not match the calibration: its digest " +
                 in.postures_digest + " differs from the calibration's input_digest " +
                 f.input_digest);
  }
  if (f.cal.postures != 0 && static_cast<int>(in.postures.size()) != f.cal.postures) {
    return Error(in.postures_name + " does not match the calibration: it has " +
                 std::to_string(in.postures.size()) +
                 " postures, the calibration was made "
                 "from " +
                 std::to_string(f.cal.postures));
  }
  if (in.postures.empty()) return Error(in.postures_name + " has no postures");
  return Status::Ok();
}

namespace {

// The RMSEs over the postures the fit used (outliers left out), before and after.
struct Metrics {
  std::array<double, kSensors> tmi_before{}, tmi_after{};
  std::array<double, 6> tensor_before{}, tensor_after{};
  std::array<double, kSensors> ref_rmse{};  // after, against the reference vectors
  size_t used = 0;
};

Metrics Measure(const Series& s, const calib::Calibration& c) {
  calib::RmseAccumulator before(c.baseline_m), after(c.baseline_m);
  Metrics m;
  for (size_t k = 0; k < s.ids.size(); ++k) {
    if (s.outlier[k]) continue;
    before.Add(s.raw[k], s.tmi[k]);
    after.Add(s.cal[k], s.tmi[k]);
    for (int n = 0; n < kSensors; ++n)
      m.ref_rmse[n] += (s.cal[k][n] - s.ref[k]).squaredNorm();
    ++m.used;
  }
  for (double& v : m.ref_rmse) v = std::sqrt(v / std::max<size_t>(m.used, 1) / 3);
  m.tmi_before = before.Tmi();
  m.tmi_after = after.Tmi();
  m.tensor_before = before.Tensor();
  m.tensor_after = after.Tensor();
  return m;
}

// The figures, in order: each a caption and the SVG gnuplot drew.
class Plots {
 public:
  explicit Plots(const ReportOptions& opt) : opt_(opt) {}
  Status Add(const std::string& caption, const std::string& body) {
    Result<std::string> svg = Gnuplot(body, opt_);
    if (!svg) return Error(svg.error());
    all_.emplace_back(caption, *svg);
    return Status::Ok();
  }
  const std::vector<std::pair<std::string, std::string>>& all() const { return all_; }

 private:
  const ReportOptions& opt_;
  std::vector<std::pair<std::string, std::string>> all_;
};

// 1-2: TMI before and after (the paper's Figures 5 and 9).
Status PlotTmi(const Series& s, const Metrics& m, Plots* plots) {
  Block tmi("tmi");
  for (size_t k = 0; k < s.ids.size(); ++k) {
    std::vector<double> row = {double(s.ids[k]), s.tmi[k]};
    for (int n = 0; n < kSensors; ++n) row.push_back(s.raw[k][n].norm());
    for (int n = 0; n < kSensors; ++n) row.push_back(s.cal[k][n].norm() - s.tmi[k]);
    row.push_back(s.outlier[k] ? 0.0 : NAN);
    tmi.Row(row);
  }
  std::ostringstream b;
  b << tmi.str() << "set xlabel 'posture'\nset ylabel 'TMI (nT)'\n"
    << "set title 'TMI before calibration: ‖r_n‖ of each sensor and the magnetometer'\n"
    << "plot $tmi u 1:2 w l lw 2 lc rgb 'black' t 'magnetometer'";
  for (int n = 0; n < kSensors; ++n) {
    b << ", $tmi u 1:" << 3 + n << " w lp pt 7 ps 0.3 lc rgb '" << kColours[n]
      << "' t 'sensor " << n + 1 << " (RMSE " << F("%.1f", m.tmi_before[n]) << " nT)'";
  }
  b << "\n";
  if (Status st = plots->Add(
          "TMI of each sensor before calibration against the magnetometer's.", b.str());
      !st)
    return st;
  std::ostringstream a;
  a << tmi.str() << "set xlabel 'posture'\nset ylabel '‖b̂_n‖ − TMI (nT)'\n"
    << "set title 'TMI after calibration, minus the magnetometer (outliers: grey "
       "bars)'\n"
    << "plot $tmi u 1:($11*0) w impulses lw 6 lc rgb '#cccccc' t 'outlier posture'";
  for (int n = 0; n < kSensors; ++n) {
    a << ", $tmi u 1:" << 7 + n << " w lp pt 7 ps 0.3 lc rgb '" << kColours[n]
      << "' t 'sensor " << n + 1 << " (RMSE " << F("%.3f", m.tmi_after[n]) << " nT)'";
  }
  a << "\n";
  return plots->Add("TMI error of each sensor after calibration.", a.str());
}

// 3-4: the six measured tensor components (Figures 6 and 10).
Status PlotTensor(const Series& s, const calib::Calibration& c, const Metrics& m,
                  Plots* plots) {
  Block ten("ten");
  for (size_t k = 0; k < s.ids.size(); ++k) {
    std::vector<double> row = {double(s.ids[k])};
    for (double v : calib::ComputeTensor(s.raw[k], c.baseline_m).measured.ToArray())
      row.push_back(v);
    for (double v : calib::ComputeTensor(s.cal[k], c.baseline_m).measured.ToArray())
      row.push_back(v);
    ten.Row(row);
  }
  for (int stage = 0; stage < 2; ++stage) {
    const auto& rm = stage == 0 ? m.tensor_before : m.tensor_after;
    std::ostringstream b;
    b << ten.str()
      << "set xlabel 'posture'\nset ylabel 'nT/m'\nset title 'Tensor components "
      << (stage == 0 ? "before" : "after")
      << " calibration (uniform field: all should be 0)'\n"
      << "plot ";
    for (int j = 0; j < 6; ++j) {
      b << (j ? ", " : "") << "$ten u 1:" << 2 + 6 * stage + j
        << " w lp pt 7 ps 0.3 lc rgb '" << kColours[j] << "' t '"
        << calib::kTensorNames[j] << " (RMSE " << F(stage == 0 ? "%.0f" : "%.3f", rm[j])
        << ")'";
    }
    b << "\n";
    if (Status st =
            plots->Add(std::string("The six measured tensor components ") +
                           (stage == 0 ? "before" : "after") + " calibration, nT/m.",
                       b.str());
        !st)
      return st;
  }
  return Status::Ok();
}

// 5-8: the spatial distribution of each sensor's components (Figure 11).
Status PlotSensors(const Series& s, const Metrics& m, const std::string& refname,
                   Plots* plots) {
  for (int n = 0; n < kSensors; ++n) {
    Block sp("sp");
    for (size_t k = 0; k < s.ids.size(); ++k) {
      sp.Row({double(s.ids[k]), s.raw[k][n].x(), s.raw[k][n].y(), s.raw[k][n].z(),
              s.cal[k][n].x(), s.cal[k][n].y(), s.cal[k][n].z(), s.ref[k].x(),
              s.ref[k].y(), s.ref[k].z()});
    }
    std::ostringstream b;
    b << sp.str() << "set xlabel 'posture'\nset ylabel 'nT'\nset title 'Sensor " << n + 1
      << ": x, y, z before (dashed), after (points) and the reference (line)'\nplot ";
    const char* axis[] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a) {
      b << (a ? ", " : "") << "$sp u 1:" << 8 + a << " w l lw 2 lc rgb '" << kColours[a]
        << "' t 'reference " << axis[a] << "', $sp u 1:" << 5 + a
        << " w p pt 7 ps 0.35 lc rgb '" << kColours[a] << "' t 'after " << axis[a]
        << "', $sp u 1:" << 2 + a << " w l dt 2 lc rgb '" << kColours[a] << "' t 'before "
        << axis[a] << "'";
    }
    b << "\n";
    if (Status st = plots->Add(
            "Sensor " + std::to_string(n + 1) +
                ": components before and after against the " + refname +
                " (RMS difference after: " + F("%.3f", m.ref_rmse[n]) + " nT).",
            b.str());
        !st)
      return st;
  }
  return Status::Ok();
}

// 9: coverage of the sphere by the field directions.
Status PlotCoverage(const Series& s, const calib::Calibration& c, Plots* plots) {
  Block cov("cov");
  for (size_t k = 0; k < s.ids.size(); ++k) {
    const Vec3 u = s.ref[k].normalized();
    cov.Row({std::atan2(u.y(), u.x()) / kDeg,
             std::asin(std::clamp(u.z(), -1.0, 1.0)) / kDeg, s.outlier[k] ? 1.0 : 0.0});
  }
  std::ostringstream b;
  b << cov.str() << "set xlabel 'azimuth of the field in the output frame (°)'\n"
    << "set ylabel 'elevation (°)'\nset xrange [-180:180]\nset yrange [-90:90]\n"
    << "set xtics 45\nset ytics 30\nset title 'Coverage of the sphere by the postures "
    << "(coverage " << F("%.3f", c.quality.coverage) << "; a full sphere gives 0.333)'\n"
    << "plot $cov u 1:($3 < 0.5 ? $2 : 1/0) w p pt 7 ps 0.6 lc rgb '#1f77b4' t "
       "'posture', "
    << "$cov u 1:($3 > 0.5 ? $2 : 1/0) w p pt 2 ps 1.2 lw 2 lc rgb '#d62728' t "
       "'outlier'\n";
  return plots->Add("Field directions of the postures on the sphere (equirectangular).",
                    b.str());
}

// 10: residuals per posture and sensor, outliers marked.
Status PlotResiduals(const Series& s, const calib::Calibration& c,
                     const std::string& refname, Plots* plots) {
  Block res("res");
  for (size_t k = 0; k < s.ids.size(); ++k) {
    std::vector<double> row = {double(s.ids[k])};
    for (int n = 0; n < kSensors; ++n)
      row.push_back(std::max((s.cal[k][n] - s.ref[k]).norm(), 1e-3));
    row.push_back(s.outlier[k] ? 1.0 : 0.0);
    res.Row(row);
  }
  std::ostringstream b;
  b << res.str()
    << "set xlabel 'posture'\nset ylabel '‖b̂_n − b_{ref}‖ (nT)'\nset logscale y\n"
    << "set title 'Residual of each sensor against the " << refname << "'\nplot ";
  for (int n = 0; n < kSensors; ++n) {
    b << (n ? ", " : "") << "$res u 1:" << 2 + n << " w lp pt 7 ps 0.3 lc rgb '"
      << kColours[n] << "' t 'sensor " << n + 1 << "'";
  }
  b << ", $res u 1:($6 > 0.5 ? $2 : 1/0) w p pt 6 ps 1.6 lw 2 lc rgb 'black' t "
       "'outlier (excluded)'\n";
  return plots->Add(
      "Residuals per posture and sensor; circled postures were excluded as outliers: " +
          (c.outliers.empty() ? std::string("none") : std::to_string(c.outliers.size())) +
          ".",
      b.str());
}

// 11 (with a temperature model): each sensor's TMI error against the posture's
// temperature, without the compensation (open) and with it (filled), on the
// postures the fit used; the coefficients ± σ are the Temperature table's.
Status PlotTemperature(const Series& s, const calib::Calibration& c, Plots* plots) {
  if (!c.temperature || s.temp.empty()) return Status::Ok();
  Block t("temp");
  size_t rows = 0;
  for (size_t k = 0; k < s.ids.size(); ++k) {
    if (s.outlier[k] || !std::isfinite(s.temp[k])) continue;
    std::vector<double> row = {s.temp[k]};
    for (int n = 0; n < kSensors; ++n)
      row.push_back(s.uncompensated[k][n].norm() - s.tmi[k]);
    for (int n = 0; n < kSensors; ++n) row.push_back(s.cal[k][n].norm() - s.tmi[k]);
    t.Row(row);
    ++rows;
  }
  if (rows == 0) return Status::Ok();
  const calib::TemperatureModel& m = *c.temperature;
  std::ostringstream b;
  b << t.str() << "set xlabel 'posture temperature (°C)'\n"
    << "set ylabel '‖b̂_n‖ − TMI (nT)'\n"
    << "set arrow from " << F("%.6g", m.t0_C) << ", graph 0 to " << F("%.6g", m.t0_C)
    << ", graph 1 nohead dt 2 lc rgb '#888888'\n"
    << "set title 'TMI error against temperature: without compensation (open), with "
       "it (filled); T_0 dashed'\n"
    << "plot ";
  for (int n = 0; n < kSensors; ++n) {
    b << (n ? ", " : "") << "$temp u 1:" << 2 + n << " w p pt 6 ps 0.6 lc rgb '"
      << kColours[n] << "' t 'sensor " << n + 1 << " without'";
    b << ", $temp u 1:" << 6 + n << " w p pt 7 ps 0.5 lc rgb '" << kColours[n]
      << "' t 'sensor " << n + 1 << " with'";
  }
  b << "\n";
  return plots->Add(
      std::string("TMI error of each sensor against the posture's "
                  "temperature, before and after temperature "
                  "compensation (coefficients ") +
          (m.source == calib::TemperatureModel::Source::kFitted ? "fitted"
                                                                : "not fitted") +
          "; their values ± σ are in the Temperature table).",
      b.str());
}

Status DrawPlots(const Series& s, const calib::Calibration& c, const Metrics& m,
                 const std::string& refname, Plots* plots) {
  Status st = PlotTmi(s, m, plots);
  if (st) st = PlotTensor(s, c, m, plots);
  if (st) st = PlotSensors(s, m, refname, plots);
  if (st) st = PlotCoverage(s, c, plots);
  if (st) st = PlotResiduals(s, c, refname, plots);
  if (st) st = PlotTemperature(s, c, plots);
  return st;
}

void WriteHead(std::ostream& h, const calib::Calibration& c) {
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
    << "<title>tensorcal calibration report: " << (c.quality.pass ? "PASS" : "FAIL")
    << "</title>\n"
    << "<style>\n"
       "body{font-family:'DejaVu Sans',Arial,sans-serif;max-width:190mm;margin:1em auto;"
       "padding:0 1em;color:#222;font-size:10.5pt}\n"
       "h1{font-size:16pt;margin:.2em 0}h2{font-size:12.5pt;border-bottom:1px solid #999;"
       "margin-top:1.4em}\n"
       ".verdict{border:3px solid;padding:.6em 1em;margin:.8em 0;border-radius:4px}\n"
       ".pass{border-color:#2a7d2a;background:#eef8ee}.fail{border-color:#b00020;"
       "background:#fdecee}\n"
       ".verdict .word{font-size:20pt;font-weight:bold}.pass .word{color:#2a7d2a}"
       ".fail .word{color:#b00020}\n"
       "table{border-collapse:collapse;font-size:9pt;margin:.4em 0}"
       "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
       "th{background:#f0f0f0}td.l,th.l{text-align:left}\n"
       "figure{margin:.8em 0;break-inside:avoid;page-break-inside:avoid}"
       "figure svg{width:100%;height:auto;display:block}"
       "figcaption{font-size:9pt;color:#444}\n"
       ".big{color:#b00020;font-weight:bold}\n"
       "@media print{body{margin:0;max-width:none}h2{break-after:avoid}}\n"
       "</style></head><body>\n";
}

void WriteVerdict(std::ostream& h, const calib::Calibration& c, size_t n_post) {
  h << "<h1>Calibration report</h1>\n<div class=\"verdict "
    << (c.quality.pass ? "pass" : "fail") << "\" id=\"verdict\"><span class=\"word\">"
    << (c.quality.pass ? "PASS" : "FAIL") << "</span> &nbsp;method <b>"
    << calib::MethodName(c.method) << "</b>, " << n_post << " postures, "
    << c.outliers.size() << " outliers excluded";
  if (c.quality.reasons.empty()) {
    h << "<p>Every quality gate passed.</p>";
  } else {
    h << "<p>Why it failed:</p><ol id=\"reasons\">";
    for (const std::string& r : c.quality.reasons)
      h << "<li>" << HtmlEscape(r) << "</li>";
    h << "</ol>";
  }
  if (!c.quality.warnings.empty()) {
    h << "<p>Warnings:</p><ul id=\"warnings\">";
    for (const std::string& w : c.quality.warnings)
      h << "<li>" << HtmlEscape(w) << "</li>";
    h << "</ul>";
  }
  h << "</div>\n";
}

void WriteSummary(std::ostream& h, const Metrics& m, const std::string& refname) {
  h << "<h2>Summary</h2>\n<table><tr><th class=\"l\"></th><th>sensor 1</th><th>sensor "
       "2</th>"
       "<th>sensor 3</th><th>sensor 4</th></tr>\n<tr><td class=\"l\">TMI RMSE before "
       "(nT)</td>";
  for (double v : m.tmi_before) h << "<td>" << F("%.2f", v) << "</td>";
  h << "</tr>\n<tr><td class=\"l\">TMI RMSE after (nT)</td>";
  for (double v : m.tmi_after) h << "<td>" << F("%.4f", v) << "</td>";
  h << "</tr>\n<tr><td class=\"l\">RMS difference from the " << HtmlEscape(refname)
    << " (nT)</td>";
  for (double v : m.ref_rmse) h << "<td>" << F("%.4f", v) << "</td>";
  h << "</tr></table>\n<table><tr><th class=\"l\">tensor RMSE (nT/m)</th>";
  for (const char* nm : calib::kTensorNames) h << "<th>" << nm << "</th>";
  h << "</tr>\n<tr><td class=\"l\">before</td>";
  for (double v : m.tensor_before) h << "<td>" << F("%.1f", v) << "</td>";
  h << "</tr>\n<tr><td class=\"l\">after</td>";
  for (double v : m.tensor_after) h << "<td>" << F("%.4f", v) << "</td>";
  h << "</tr></table>\n<p>RMSEs over the " << m.used << " postures the fit used.</p>\n";
}

void WritePlots(std::ostream& h, const Plots& plots) {
  h << "<h2>Plots</h2>\n";
  for (size_t k = 0; k < plots.all().size(); ++k) {
    h << "<figure class=\"plot\" id=\"plot-" << k + 1 << "\">" << plots.all()[k].second
      << "<figcaption>Figure " << k + 1 << ". " << HtmlEscape(plots.all()[k].first)
      << "</figcaption></figure>\n";
  }
}

// Parameters with standard deviations.
void WriteParameters(std::ostream& h, const calib::Calibration& c,
                     const std::string& refname) {
  h << "<h2>Parameters</h2>\n<p>Value ± one standard deviation (Ceres covariance, scaled "
       "by "
       "the residual variance). Misalignment is relative to the output frame ("
    << HtmlEscape(refname) << ").</p>\n<table><tr><th class=\"l\">parameter</th>";
  for (int n = 1; n <= kSensors; ++n) h << "<th>sensor " << n << "</th>";
  if (c.reference) h << "<th>reference</th>";
  h << "</tr>\n";
  for (int j = 0; j < calib::kSensorParams; ++j) {
    h << "<tr><td class=\"l\">" << calib::kParams[j].symbol
      << (calib::kParams[j].unit[0] ? std::string(" (") + calib::kParams[j].unit + ")"
                                    : "")
      << "</td>";
    for (const calib::SensorCalibration& sc : c.sensors) {
      std::optional<double> sd;
      if (sc.stddev) sd = (*sc.stddev)[j];
      h << "<td>" << ParamCell(j, sc.params.ToArray()[j], sd) << "</td>";
    }
    if (c.reference) {
      if (j < 9) {
        std::optional<double> sd;
        if (c.reference->stddev) sd = (*c.reference->stddev)[j];
        h << "<td>" << ParamCell(j, c.reference->params.ToArray()[j], sd) << "</td>";
      } else {
        h << "<td>—</td>";
      }
    }
    h << "</tr>\n";
  }
  h << "</table>\n";
}

// One cell pair of the change table: the change and its size in combined σ.
void WriteChangeCells(std::ostream& h, const calib::SensorCalibration& now,
                      const calib::SensorCalibration& before, int j) {
  const double a = now.params.ToArray()[j], b = before.params.ToArray()[j];
  const double u = calib::IsAngleParam(j) ? 1 / kDeg : 1;
  h << "<td>" << F("%.4g", (a - b) * u) << "</td>";
  if (now.stddev && before.stddev) {
    const double sa = (*now.stddev)[j], sb = (*before.stddev)[j];
    const double z = (a - b) / std::sqrt(sa * sa + sb * sb);
    h << "<td" << (std::abs(z) > 3 ? " class=\"big\"" : "") << ">" << F("%.2f", z)
      << "</td>";
  } else {
    h << "<td>—</td>";
  }
}

// The change from a previous calibration (the paper's Table 6).
void WriteChanges(std::ostream& h, const calib::Calibration& c, const ReportInputs& in) {
  const calib::Calibration& p = in.previous->cal;
  h << "<h2>Change from the previous calibration</h2>\n<p>Against "
    << HtmlEscape(in.previous_name) << " (" << HtmlEscape(in.previous->created)
    << "): each parameter's change in units of the "
    << "combined standard deviation √(σ₁² + σ₂²), the paper's Table 6 reproducibility "
       "check. "
    << "Changes beyond 3σ are <span class=\"big\">marked</span>.</p>\n<table "
       "id=\"changes\">"
    << "<tr><th class=\"l\">parameter</th>";
  for (int n = 1; n <= kSensors; ++n) h << "<th>sensor " << n << " Δ</th><th>Δ/σ</th>";
  h << "</tr>\n";
  for (int j = 0; j < calib::kSensorParams; ++j) {
    h << "<tr><td class=\"l\">" << calib::kParams[j].symbol << "</td>";
    for (int n = 0; n < kSensors; ++n) WriteChangeCells(h, c.sensors[n], p.sensors[n], j);
    h << "</tr>\n";
  }
  h << "</table>\n";
}

// The span of the inputs: time and TMI ranges, and the TMI's drift (nT/h).
struct InputSpan {
  double tmin = 0, tmax = 0, t0 = 0, t1 = 0, drift_nT_per_h = 0;
};

InputSpan SpanOf(const Series& s) {
  const size_t n_post = s.ids.size();
  InputSpan r{s.tmi[0], s.tmi[0], s.time[0], s.time[0], 0};
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t k = 0; k < n_post; ++k) {
    r.tmin = std::min(r.tmin, s.tmi[k]);
    r.tmax = std::max(r.tmax, s.tmi[k]);
    r.t0 = std::min(r.t0, s.time[k]);
    r.t1 = std::max(r.t1, s.time[k]);
    sx += s.time[k];
    sy += s.tmi[k];
    sxx += s.time[k] * s.time[k];
    sxy += s.time[k] * s.tmi[k];
  }
  const double den = n_post * sxx - sx * sx;
  r.drift_nT_per_h = den > 0 ? (n_post * sxy - sx * sy) / den * 3600 : 0;
  return r;
}

void WriteInputs(std::ostream& h, const ReportInputs& in, const Series& s,
                 const std::string& refname) {
  const calib::Calibration& c = in.calibration.cal;
  const InputSpan span = SpanOf(s);
  h << "<h2>Inputs</h2>\n<table>"
    << "<tr><td class=\"l\">postures</td><td class=\"l\">" << s.ids.size() << " ("
    << c.outliers.size() << " excluded as outliers" << (c.outliers.empty() ? "" : ": ");
  for (size_t k = 0; k < c.outliers.size(); ++k) h << (k ? " " : "") << c.outliers[k];
  h << ")</td></tr>\n<tr><td class=\"l\">time span</td><td class=\"l\">"
    << F("%.1f", span.t0) << " s to " << F("%.1f", span.t1) << " s ("
    << F("%.1f", (span.t1 - span.t0) / 60) << " min)</td></tr>\n"
    << "<tr><td class=\"l\">TMI range</td><td class=\"l\">" << F("%.2f", span.tmin)
    << " to " << F("%.2f", span.tmax) << " nT (" << F("%.2f", span.tmax - span.tmin)
    << " nT)</td></tr>\n"
    << "<tr><td class=\"l\">TMI drift (linear fit)</td><td class=\"l\">"
    << F("%.2f", span.drift_nT_per_h)
    << " nT/h</td></tr>\n<tr><td class=\"l\">method</td><td class=\"l\">"
    << calib::MethodName(c.method) << " (output frame: " << HtmlEscape(refname)
    << ")</td></tr>\n"
    << "<tr><td class=\"l\">baseline</td><td class=\"l\">" << F("%.4f", c.baseline_m)
    << " m</td></tr>\n"
    << "<tr><td class=\"l\">coverage, condition</td><td class=\"l\">"
    << F("%.4f", c.quality.coverage) << ", " << F("%.3g", c.quality.condition)
    << "</td></tr>\n"
    << "<tr><td class=\"l\">posture file</td><td class=\"l\">"
    << HtmlEscape(in.postures_name) << ", " << HtmlEscape(in.postures_digest)
    << "</td></tr>\n"
    << "<tr><td class=\"l\">calibration created</td><td class=\"l\">"
    << HtmlEscape(in.calibration.created)
    << "</td></tr>\n<tr><td class=\"l\">software</td><td "
       "class=\"l\">tensorcal " TENSORCAL_VERSION
       "</td></tr>\n</table>\n</body></html>\n";
}

}  // namespace

Result<std::string> RenderReport(const ReportInputs& in, const ReportOptions& opt) {
  if (Status s = CheckMatch(in); !s) return Error(s.error());
  const calib::Calibration& c = in.calibration.cal;
  const Series s = Compute(in);
  const std::string refname = ReferenceName(c);
  const Metrics m = Measure(s, c);
  Plots plots(opt);
  if (Status st = DrawPlots(s, c, m, refname, &plots); !st) return Error(st.error());
  std::ostringstream h;
  WriteHead(h, c);
  WriteVerdict(h, c, s.ids.size());
  WriteSummary(h, m, refname);
  if (c.site) h << SiteSection(c);
  if (c.temperature) h << TemperatureSection(c, in, s.outlier);
  WritePlots(h, plots);
  WriteParameters(h, c, refname);
  if (in.previous) WriteChanges(h, c, in);
  WriteInputs(h, in, s, refname);
  return h.str();
}

}  // namespace tensorcal::report
