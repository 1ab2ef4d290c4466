#include "usard/core/worldmodel/assignment.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace usard::worldmodel {
namespace {
/// Stands for a forbidden pair inside the solver: finite, so that the
/// potentials stay finite, and larger than any sum of allowed costs.
constexpr double kLarge = 1e12;
}  // namespace

void AssignmentSolver::reserve(std::size_t rows, std::size_t columns) {
  u_.reserve(rows + 1);
  v_.reserve(columns + 1);
  min_to_.reserve(columns + 1);
  row_of_.reserve(columns + 1);
  way_.reserve(columns + 1);
  used_.reserve(columns + 1);
}

double AssignmentSolver::solve(std::span<const double> cost, std::size_t rows, std::size_t columns,
                               std::span<int> row_to_column) {
  assert(rows <= columns && cost.size() >= rows * columns && row_to_column.size() >= rows);
  std::fill(row_to_column.begin(), row_to_column.begin() + static_cast<std::ptrdiff_t>(rows), -1);
  if (rows == 0) return 0.0;
  const auto at = [&](std::size_t r, std::size_t c) {  // 1-based, as the method is written
    const double x = cost[(r - 1) * columns + (c - 1)];
    return std::isfinite(x) ? x : kLarge;
  };
  u_.assign(rows + 1, 0.0);
  v_.assign(columns + 1, 0.0);
  row_of_.assign(columns + 1, 0);  // column 0 is the virtual start
  way_.assign(columns + 1, 0);
  for (std::size_t r = 1; r <= rows; ++r) {
    row_of_[0] = r;
    std::size_t column = 0;
    min_to_.assign(columns + 1, std::numeric_limits<double>::infinity());
    used_.assign(columns + 1, 0);
    // Grow an alternating tree from row r until it reaches a free column.
    do {
      used_[column] = 1;
      const std::size_t row = row_of_[column];
      double delta = std::numeric_limits<double>::infinity();
      std::size_t next = 0;
      for (std::size_t c = 1; c <= columns; ++c) {
        if (used_[c] != 0) continue;
        const double reduced = at(row, c) - u_[row] - v_[c];
        if (reduced < min_to_[c]) {
          min_to_[c] = reduced;
          way_[c] = column;
        }
        if (min_to_[c] < delta) {
          delta = min_to_[c];
          next = c;
        }
      }
      for (std::size_t c = 0; c <= columns; ++c) {
        if (used_[c] != 0) {
          u_[row_of_[c]] += delta;
          v_[c] -= delta;
        } else {
          min_to_[c] -= delta;
        }
      }
      column = next;
    } while (row_of_[column] != 0);
    // Flip the augmenting path.
    do {
      const std::size_t previous = way_[column];
      row_of_[column] = row_of_[previous];
      column = previous;
    } while (column != 0);
  }
  double total = 0.0;
  for (std::size_t c = 1; c <= columns; ++c) {
    const std::size_t r = row_of_[c];
    if (r == 0) continue;
    const double x = cost[(r - 1) * columns + (c - 1)];
    if (!std::isfinite(x)) continue;  // only a forbidden pair was left for this row
    row_to_column[r - 1] = static_cast<int>(c - 1);
    total += x;
  }
  return total;
}

void GlobalNearestNeighbour::reserve(std::size_t hypotheses, std::size_t objects) {
  solver_.reserve(hypotheses, objects + hypotheses);
  cost_.reserve(hypotheses * (objects + hypotheses));
  assignment_.reserve(hypotheses);
}

void GlobalNearestNeighbour::associate(std::span<const double> distance2, std::size_t hypotheses, std::size_t objects,
                                       double new_object_cost, std::span<int> hypothesis_to_object) {
  // One "new object" column per hypothesis, each open to every hypothesis at
  // the gate's cost: rows <= columns always holds.
  const std::size_t columns = objects + hypotheses;
  cost_.assign(hypotheses * columns, new_object_cost);
  for (std::size_t h = 0; h < hypotheses; ++h) {
    std::copy_n(distance2.begin() + static_cast<std::ptrdiff_t>(h * objects), objects,
                cost_.begin() + static_cast<std::ptrdiff_t>(h * columns));
  }
  assignment_.assign(hypotheses, -1);
  solver_.solve(cost_, hypotheses, columns, assignment_);
  for (std::size_t h = 0; h < hypotheses; ++h) {
    const int c = assignment_[h];
    hypothesis_to_object[h] = c >= 0 && static_cast<std::size_t>(c) < objects ? c : -1;
  }
}

}  // namespace usard::worldmodel
