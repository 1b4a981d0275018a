#include "fleetmpc/fleet/plan_check.hpp"

#include <cmath>

namespace fleetmpc {

int checkPairPlans(const FleetController& c, int stages, double below,
                   std::vector<PairPlanConflict>* conflicts, std::vector<char>* unsafe) {
  if (below <= 0.0) return 0;
  const double below2 = below * below;
  const int n = c.droneCount();
  int pairs = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      for (int k = 1; k <= stages; ++k) {
        const double d2 = (c.predictedPosition(i, k) - c.predictedPosition(j, k)).squaredNorm();
        if (d2 >= below2) continue;
        const double d = std::sqrt(d2);
        PairPlanConflict& a = (*conflicts)[i];
        PairPlanConflict& b = (*conflicts)[j];
        if (a.other < 0) a = {j, k, d};
        if (b.other < 0) b = {i, k, d};
        (*unsafe)[i] = (*unsafe)[j] = 1;
        ++pairs;
        break;
      }
    }
  }
  return pairs;
}

}  // namespace fleetmpc
