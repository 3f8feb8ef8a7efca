// The whole chain: the live engine over every frame, then the end of the survey,
// so that the batch command and the daemon cannot disagree.
#include "locate/locate.h"

#include "locate/live.h"

namespace tensorcal::locate {

Survey FindTargets(const std::vector<Frame>& frames, const Options& o) {
  LiveLocator live(o);
  live.Add(frames);
  live.Finish();
  return live.Summary();
}

}  // namespace tensorcal::locate
