#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "usard/core/worldmodel/assignment.hpp"

namespace usard::worldmodel {
namespace {

/// The smallest total over every way to give each row a distinct column
/// (forbidden pairs may not be used; a row may stay without one only when
/// no allowed column is left, scored as `unassigned_cost`).
double bruteForce(const std::vector<double>& cost, std::size_t rows, std::size_t columns) {
  std::vector<int> perm(columns);
  std::iota(perm.begin(), perm.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  do {
    double total = 0.0;
    bool ok = true;
    for (std::size_t r = 0; r < rows && ok; ++r) {
      const double c = cost[r * columns + static_cast<std::size_t>(perm[r])];
      if (!std::isfinite(c)) ok = false;
      total += c;
    }
    if (ok) best = std::min(best, total);
  } while (std::next_permutation(perm.begin(), perm.end()));
  return best;
}

TEST(AssignmentSolver, FindsTheBruteForceOptimumOnRandomMatrices) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  AssignmentSolver solver;
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t rows = 1 + trial % 5;
    const std::size_t columns = rows + static_cast<std::size_t>(trial % 3);
    std::vector<double> cost(rows * columns);
    for (double& c : cost) c = u(rng) < 1.0 ? AssignmentSolver::kForbidden : u(rng);
    const double expected = bruteForce(cost, rows, columns);
    if (!std::isfinite(expected)) continue;  // no complete assignment: covered below
    std::vector<int> assignment(rows);
    const double total = solver.solve(cost, rows, columns, assignment);
    EXPECT_NEAR(total, expected, 1e-9) << "trial " << trial;
    std::vector<int> used;
    for (std::size_t r = 0; r < rows; ++r) {
      ASSERT_GE(assignment[r], 0);
      EXPECT_TRUE(std::isfinite(cost[r * columns + static_cast<std::size_t>(assignment[r])]));
      used.push_back(assignment[r]);
    }
    std::sort(used.begin(), used.end());
    EXPECT_EQ(std::adjacent_find(used.begin(), used.end()), used.end()) << "two rows on one column";
  }
}

TEST(GlobalNearestNeighbour, TwoHypothesesNeverShareAnObjectWhileAnotherGoesFree) {
  GlobalNearestNeighbour gnn;
  gnn.reserve(4, 4);
  // Both hypotheses are nearest to object 0; greedy nearest neighbour would
  // give object 0 to both (or to the first and leave object 1 unused).
  const double f = AssignmentSolver::kForbidden;
  const std::vector<double> d2{0.10, 0.30,  //
                               0.05, 0.90};
  std::vector<int> out(2);
  gnn.associate(d2, 2, 2, 1.0, out);
  EXPECT_EQ(out[0], 1);
  EXPECT_EQ(out[1], 0);
  // A hypothesis whose only candidates are outside the gate gets none.
  const std::vector<double> gated{0.2, f,  //
                                  f, f};
  gnn.associate(gated, 2, 2, 1.0, out);
  EXPECT_EQ(out[0], 0);
  EXPECT_EQ(out[1], -1);
  // Leaving a hypothesis free costs the gate: 0.6 + 0.3 beats 0.1 + 1.0 (new).
  const std::vector<double> trade{0.1, 0.6,  //
                                  0.3, f};
  gnn.associate(trade, 2, 2, 1.0, out);
  EXPECT_EQ(out[0], 1);
  EXPECT_EQ(out[1], 0);
  // No objects at all.
  gnn.associate({}, 2, 0, 1.0, out);
  EXPECT_EQ(out[0], -1);
  EXPECT_EQ(out[1], -1);
}

}  // namespace
}  // namespace usard::worldmodel
