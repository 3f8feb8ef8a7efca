// An earlier session in a state folder, for the tests of [calibration] combine
// (the config check, reload, a running session).
#pragma once

#include <filesystem>
#include <fstream>
#include <string>

#include "calib/posture.h"
#include "formats/posture_csv.h"

namespace tensorcal::testing {

// STATE_DIR/sessions/NAME/postures.csv with one posture that reads, of id `id`.
inline void WriteEarlierSession(const std::filesystem::path& state_dir,
                                const std::string& name, int id = 1) {
  calib::Posture p;
  p.id = id;
  p.tmi = 50000;
  for (calib::Vec3& r : p.raw) r = calib::Vec3(50000, 0, 0);
  const std::filesystem::path d = state_dir / "sessions" / name;
  std::filesystem::create_directories(d);
  std::ofstream(d / "postures.csv") << formats::FormatPostureCsv({p}, "test");
}

}  // namespace tensorcal::testing
