// The corrected-output CSV (docs/formats.md#corrected-csv).
#include "formats/corrected_csv.h"

#include <charconv>

#include "calib/tensor.h"

namespace tensorcal::formats {

namespace {

// The header line: the corrected readings, the tensor, and with a temperature
// model its predicted error and flag.
std::string Header(bool temperature) {
  std::string out = "posture,time_s";
  for (int n = 1; n <= calib::kSensors; ++n) {
    for (char a : {'x', 'y', 'z'}) {
      out += ",b" + std::to_string(n) + "_" + a + "_nT";
    }
  }
  out += ",bo_x_nT,bo_y_nT,bo_z_nT,tmi_nT,Bxx,Bxy,Bxz,Byx,Byy,Byz,Bzz";
  out += temperature ? ",temp_predicted_error_nT,temp_out_of_range\n" : "\n";
  return out;
}

}  // namespace

std::string FormatCorrectedCsv(const calib::Calibration& cal,
                               const calib::PostureSet& postures,
                               const calib::TemperatureErrorModel::Limits& limits,
                               Extrapolation* flagged) {
  const calib::TemperatureErrorModel errors(cal);
  std::string out = Header(errors.has_model());
  const calib::Corrector correct(cal);
  // The shortest text that reads back as the same double: a client that checks
  // its own correction against this file (clients/python) can agree to the last bit,
  // which the %.6f used before could not for small tensor components.
  char buf[32];
  auto num = [&](double v) {
    buf[0] = ',';
    out.append(buf, std::to_chars(buf + 1, buf + sizeof buf, v).ptr);
  };
  for (const calib::Posture& p : postures) {
    const calib::PostureVectors b = correct(p);
    const calib::Tensor t = calib::ComputeTensor(b, cal.baseline_m);
    out += std::to_string(p.id);
    num(p.time_s);
    for (const calib::Vec3& v : b) {
      num(v.x());
      num(v.y());
      num(v.z());
    }
    num(t.centre.x());
    num(t.centre.y());
    num(t.centre.z());
    num(t.tmi);
    for (double g : t.measured.ToArray()) num(g);
    num(t.bzz);
    if (errors.has_model()) {
      std::array<double, calib::kSensors> temp{};
      for (int n = 0; n < calib::kSensors; ++n)
        temp[n] = calib::HeadTemp(p, n).value_or(0);
      const auto a = errors.Assess(temp, t.tmi, limits);
      if (a.predicted_error_nT) {
        num(*a.predicted_error_nT);
      } else {
        out += ",";
      }
      out += a.out_of_range ? ",1" : ",0";
      if (flagged && a.out_of_range) {
        ++flagged->rows;
        if (a.predicted_error_nT.value_or(0) >= flagged->worst_nT) {
          flagged->worst_nT = a.predicted_error_nT.value_or(0);
          flagged->worst_at_C = calib::MeanHeadTemp(temp);
        }
      }
    }
    out += "\n";
  }
  return out;
}

}  // namespace tensorcal::formats
