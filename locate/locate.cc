// The whole chain: background, detection, first estimate, fit; one target each.
#include "locate/locate.h"

#include <algorithm>
#include <cstdio>

#include "locate/internal.h"

namespace tensorcal::locate {
namespace {

std::string Where(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "candidate at E %.2f N %.2f: ", p.x(), p.y());
  return buf;
}

// Two fits of different candidates that converged onto the same source: the one
// with the larger SNR stays.
std::vector<Target> WithoutDuplicates(std::vector<Target> found, const Options& o,
                                      Survey* s) {
  std::sort(found.begin(), found.end(),
            [](const Target& a, const Target& b) { return a.snr > b.snr; });
  std::vector<Target> kept;
  for (const Target& t : found) {
    const auto same = std::find_if(kept.begin(), kept.end(), [&](const Target& k) {
      return detail::HorizontalDistance(k.position_enu, t.position_enu) <
             o.min_separation_m;
    });
    if (same == kept.end()) {
      kept.push_back(t);
      continue;
    }
    ++s->rejected;
    s->reasons.push_back(Where(t.first_guess_enu) +
                         "its fit converged onto a stronger candidate's target");
    same->passes = std::max(same->passes, t.passes);
  }
  return kept;
}

}  // namespace

Survey FindTargets(const std::vector<Frame>& frames, const Options& o) {
  Survey s;
  const Background bg = RemoveBackground(frames, o);
  s.skipped_no_fix = bg.skipped_no_fix;
  s.skipped_no_heading = bg.skipped_no_heading;
  const Detection d = Detect(bg, o);
  s.candidates = d.candidates.size();
  std::vector<Target> found;
  for (const Candidate& c : d.candidates) {
    const FirstGuess g = FirstEstimate(bg, c, o);
    FitResult r = FitDipole(bg, c, g, o);
    if (r.target) {
      found.push_back(*r.target);
    } else {
      ++s.rejected;
      s.reasons.push_back(Where(bg.frames[c.frame].centre_enu) + r.rejected);
    }
  }
  s.targets = WithoutDuplicates(std::move(found), o, &s);
  std::sort(s.targets.begin(), s.targets.end(),
            [](const Target& a, const Target& b) { return a.utc_ns < b.utc_ns; });
  for (size_t i = 0; i < s.targets.size(); ++i) s.targets[i].id = static_cast<int>(i + 1);
  return s;
}

}  // namespace tensorcal::locate
