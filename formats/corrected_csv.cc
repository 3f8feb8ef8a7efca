// The corrected-output CSV of SPEC §9.3.
#include "formats/corrected_csv.h"

#include <cstdio>

#include "calib/tensor.h"

namespace tensorcal::formats {

std::string FormatCorrectedCsv(const calib::Calibration& cal,
                               const calib::PostureSet& postures) {
  std::string out = "posture,time_s";
  for (int n = 1; n <= calib::kSensors; ++n) {
    for (char a : {'x', 'y', 'z'}) {
      out += ",b" + std::to_string(n) + "_" + a + "_nT";
    }
  }
  out += ",bo_x_nT,bo_y_nT,bo_z_nT,tmi_nT,Bxx,Bxy,Bxz,Byx,Byy,Byz,Bzz\n";
  const calib::Corrector correct(cal);
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, ",%.6f", v);
    out += buf;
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
    out += "\n";
  }
  return out;
}

}  // namespace tensorcal::formats
