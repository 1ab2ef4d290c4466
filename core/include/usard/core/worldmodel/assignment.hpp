#pragma once

#include <cstddef>
#include <limits>
#include <span>
#include <vector>

namespace usard::worldmodel {

/// Minimum-cost assignment of rows to columns (the Hungarian method with
/// potentials, O(rows^2 * columns)), for rows <= columns: every row gets a
/// distinct column and the sum of their costs is the smallest there is.
/// A forbidden pair has cost kForbidden; a row whose best assignment uses a
/// forbidden pair gets none.
///
/// Buffers grow to the largest problem seen and are reused: a solver that
/// has been reserved for a size does not allocate for problems up to it.
class AssignmentSolver {
 public:
  static constexpr double kForbidden = std::numeric_limits<double>::infinity();

  void reserve(std::size_t rows, std::size_t columns);

  /// `cost` is rows x columns, row-major. Writes each row's column, or -1,
  /// into `row_to_column` (rows entries) and returns the total cost of the
  /// pairs made. Needs rows <= columns.
  double solve(std::span<const double> cost, std::size_t rows, std::size_t columns, std::span<int> row_to_column);

 private:
  std::vector<double> u_, v_, min_to_;
  std::vector<std::size_t> row_of_, way_;
  std::vector<char> used_;
};

/// Global nearest-neighbour association of one frame's hypotheses with the
/// objects: each hypothesis to at most one object and each object to at
/// most one hypothesis, minimising the sum of squared Mahalanobis distances,
/// where a hypothesis left without an object costs `new_object_cost` (the
/// gate). Pairs outside the gate are kForbidden in `distance2`
/// (hypotheses x objects, row-major). Writes each hypothesis's object or -1.
class GlobalNearestNeighbour {
 public:
  void reserve(std::size_t hypotheses, std::size_t objects);
  void associate(std::span<const double> distance2, std::size_t hypotheses, std::size_t objects, double new_object_cost,
                 std::span<int> hypothesis_to_object);

 private:
  AssignmentSolver solver_;
  std::vector<double> cost_;
  std::vector<int> assignment_;
};

}  // namespace usard::worldmodel
