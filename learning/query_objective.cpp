#include "learning/query_objective.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

#include "learning/vector_math.hpp"

namespace dempref {
namespace {

// Doubles in the largest per-chunk buffer: keeps a chunk's working set in L1/L2.
constexpr Eigen::Index kChunkBudget = 32768;
constexpr Eigen::Index kMaxChunkRows = 512;
constexpr Eigen::Index kMinChunkRows = 8;
// Rewards beyond this are refused: exp and sums of them must stay finite on the exact path too.
constexpr double kMaxReward = 1e300;

std::string ShapeText(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

using Node = QueryObjective::Node;
constexpr int kLanes = QueryObjective::kLanes;

Eigen::Index RoundUpToLanes(Eigen::Index rows) { return (rows + kLanes - 1) / kLanes * kLanes; }

// Rows of a buffer whose columns the kernels read side by side: whole blocks, and an odd number of
// them, so that one row's columns do not all fall into the same cache set (512 rows = 4 KiB
// apart did: the kernels ran at L2 speed).
Eigen::Index BufferRows(Eigen::Index rows) {
  const Eigen::Index blocks = (rows + kLanes - 1) / kLanes;
  return (blocks % 2 == 0 ? blocks + 1 : blocks) * kLanes;
}

// What the answer-tree kernels read and write for one chunk. Column c of an input buffer starts at
// input + c * stride; the block buffers hold kLanes doubles per column.
struct TreeChunk {
  QueryObjective::TreeKernel kernel;
  const Node* nodes;
  int num_nodes;
  int first_leaf;  // the leaves (answers) are the last nodes
  int num_columns;
  int num_subsets;
  const std::vector<std::vector<int>>* subsets_of_item;
  const double* relative_rewards;
  const double* exp_rewards;
  const double* inverse_sums;
  const double* log_sums;
  Eigen::Index stride;
  Eigen::Index offset;  // first row
  Eigen::Index rows;    // valid rows; the buffers hold them rounded up to whole blocks
  double* node_probability;
  double* node_log_probability;
  double* node_weight;
  double* item_weights;
  double* subset_weights;
  double* answer_sums;     // accumulated
  double* entropy_sums;    // accumulated
  const double* log_mean;  // per answer (gradient)
  double* d_rewards;       // column c at d_rewards + c * d_stride, chunk-relative rows
  Eigen::Index d_stride;
};

// SIMD through the GCC/clang vector extension, one register wide: SSE2's 2 doubles or AVX2's 4.
// A block of kLanes samples is kLanes / kWidth registers; every operation is elementwise, so
// both widths compute exactly the same numbers.
// Vectors never cross a call boundary here (every function taking one is inlined), so GCC's note
// that AVX vectors passed by value change the ABI does not apply (it is emitted at the end of the
// file, so it stays off from here on).
#pragma GCC diagnostic ignored "-Wpsabi"

// The kernels' loop bodies are lambdas (one body for run-time and compile-time trees); inlined,
// they compile for the target of the kernel that calls them (baseline, AVX2 or AVX-512).
#define DEMPREF_INLINE_LAMBDA __attribute__((always_inline))

struct TwoWide {
  using Vector = double __attribute__((vector_size(16)));
  static constexpr int kWidth = 2;
  // At any double's address: memcpy is an unaligned vector load or store (clang does not lower
  // the alignment of a vector typedef, so a cast would assume 16 or 32 bytes).
  [[gnu::always_inline]] static Vector Load(const double* p) {
    Vector v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  [[gnu::always_inline]] static void Store(double* p, Vector v) { std::memcpy(p, &v, sizeof v); }
};
struct FourWide {
  using Vector = double __attribute__((vector_size(32)));
  static constexpr int kWidth = 4;
  // At any double's address: memcpy is an unaligned vector load or store (clang does not lower
  // the alignment of a vector typedef, so a cast would assume 16 or 32 bytes).
  [[gnu::always_inline]] static Vector Load(const double* p) {
    Vector v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  [[gnu::always_inline]] static void Store(double* p, Vector v) { std::memcpy(p, &v, sizeof v); }
};
static_assert(kLanes % FourWide::kWidth == 0, "a block is whole vectors");
// AVX-512: one vector is a whole block.
struct EightWide {
  using Vector = double __attribute__((vector_size(64)));
  static constexpr int kWidth = 8;
  [[gnu::always_inline]] static Vector Load(const double* p) {
    Vector v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  [[gnu::always_inline]] static void Store(double* p, Vector v) { std::memcpy(p, &v, sizeof v); }
};

// A block's per-node (or per-item, per-subset) values: one column of kLanes samples each.
// BufferColumns keeps them in workspace memory (any tree); LocalColumns in a local array of
// vectors, which the compiler keeps in registers once every index is a constant.
template <class S>
struct BufferColumns {
  using V = typename S::Vector;
  double* data;
  [[gnu::always_inline]] V Load(int column, int h) const {
    return S::Load(data + column * kLanes + h * S::kWidth);
  }
  [[gnu::always_inline]] void Store(int column, int h, V value) const {
    S::Store(data + column * kLanes + h * S::kWidth, value);
  }
};
template <class S, int kColumns>
struct LocalColumns {
  using V = typename S::Vector;
  V values[kColumns][kLanes / S::kWidth];
  explicit LocalColumns(const double* /*no memory: locals*/) {}
  [[gnu::always_inline]] V Load(int column, int h) const { return values[column][h]; }
  [[gnu::always_inline]] void Store(int column, int h, V value) { values[column][h] = value; }
};

// f(0), f(1), ..., f(N − 1), each index a compile-time constant.
template <class F, int... kIndex>
[[gnu::always_inline]] inline void Unrolled(F&& f, std::integer_sequence<int, kIndex...>) {
  (f(std::integral_constant<int, kIndex>{}), ...);
}

// The answer tree as the kernels walk it. RuntimeTree reads any shape from the objective's
// tables. CompiledTree<Shape> is one small shape known at compile time: its loops unroll with
// constant indices and a block's per-node values stay in registers. Both run the same operations
// in the same order, so their results are bit for bit the same.
struct RuntimeTree {
  // Copies, so that the kernels' stores (memcpy, which may alias anything) cannot be taken to
  // change them.
  const Node* const nodes;
  const int num_nodes, first_leaf, num_columns, num_subsets;
  const std::vector<std::vector<int>>* const subsets_of_item;
  explicit RuntimeTree(const TreeChunk& c)
      : nodes(c.nodes),
        num_nodes(c.num_nodes),
        first_leaf(c.first_leaf),
        num_columns(c.num_columns),
        num_subsets(c.num_subsets),
        subsets_of_item(c.subsets_of_item) {}
  template <class S>
  struct Storage {
    BufferColumns<S> probability, log_probability, weight, items, subsets;
    explicit Storage(const TreeChunk& c)
        : probability{c.node_probability},
          log_probability{c.node_log_probability},
          weight{c.node_weight},
          items{c.item_weights},
          subsets{c.subset_weights} {}
  };
  [[gnu::always_inline]] Node node(int v) const { return nodes[v]; }
  template <class F>
  [[gnu::always_inline]] void ForNodes(F&& f) const {
    for (int v = 0; v < num_nodes; ++v) f(v);
  }
  template <class F>
  [[gnu::always_inline]] void ForNodesBackward(F&& f) const {
    for (int v = num_nodes - 1; v >= 0; --v) f(v);
  }
  template <class F>
  [[gnu::always_inline]] void ForInnerNodes(F&& f) const {
    for (int v = 0; v < first_leaf; ++v) f(v);
  }
  template <class F>
  [[gnu::always_inline]] void ForLeaves(F&& f) const {
    for (int v = first_leaf; v < num_nodes; ++v) f(v);
  }
  template <class F>
  [[gnu::always_inline]] void ForColumns(F&& f) const {
    for (int i = 0; i < num_columns; ++i) f(i);
  }
  template <class F>
  [[gnu::always_inline]] void ForSubsets(F&& f) const {
    for (int m = 0; m < num_subsets; ++m) f(m);
  }
  template <class F>
  [[gnu::always_inline]] void ForSubsetsOf(int item, F&& f) const {
    for (int m : (*subsets_of_item)[item]) f(m);
  }
};

// Shapes with compile-time kernels, as the constructor builds their tables (it checks they are
// equal before it picks one). Two choices: rankings and pick-best of 2.
struct TwoChoices {
  static constexpr int kNodes = 2, kFirstLeaf = 0, kColumns = 2, kSubsets = 1;
  static constexpr int kSubsetsPerItem = 1;
  static constexpr Node kTree[kNodes] = {{-1, 0, 0, 0}, {-1, 1, 0, 1}};
  static constexpr unsigned kSubsetMasks[kSubsets] = {0b11};
  static constexpr int kSubsetsOfItem[kColumns][kSubsetsPerItem] = {{0}, {0}};
};
// One pick of three: pick-best of 3, or of 2 with "about the same".
struct ThreeChoices {
  static constexpr int kNodes = 3, kFirstLeaf = 0, kColumns = 3, kSubsets = 1;
  static constexpr int kSubsetsPerItem = 1;
  static constexpr Node kTree[kNodes] = {{-1, 0, 0, 0}, {-1, 1, 0, 1}, {-1, 2, 0, 2}};
  static constexpr unsigned kSubsetMasks[kSubsets] = {0b111};
  static constexpr int kSubsetsOfItem[kColumns][kSubsetsPerItem] = {{0}, {0}, {0}};
};
// Rankings of 3: the first pick out of all three, the second out of the two left (answers in
// lexicographic order, 012 021 102 120 201 210).
struct RankingOfThree {
  static constexpr int kNodes = 9, kFirstLeaf = 3, kColumns = 3, kSubsets = 4;
  static constexpr int kSubsetsPerItem = 3;
  static constexpr Node kTree[kNodes] = {{-1, 0, 0, -1}, {-1, 1, 0, -1}, {-1, 2, 0, -1},
                                         {0, 1, 1, 0},   {0, 2, 1, 1},   {1, 0, 2, 2},
                                         {1, 2, 2, 3},   {2, 0, 3, 4},   {2, 1, 3, 5}};
  static constexpr unsigned kSubsetMasks[kSubsets] = {0b111, 0b110, 0b101, 0b011};
  static constexpr int kSubsetsOfItem[kColumns][kSubsetsPerItem] = {
      {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
};

template <class Shape>
struct CompiledTree {
  template <class S>
  struct Storage {
    LocalColumns<S, Shape::kNodes + 1> probability{nullptr}, log_probability{nullptr},
        weight{nullptr};
    LocalColumns<S, Shape::kColumns> items{nullptr};
    LocalColumns<S, Shape::kSubsets> subsets{nullptr};
    explicit Storage(const TreeChunk& /*locals*/) {}
  };
  template <class I>
  [[gnu::always_inline]] static constexpr Node node(I) {
    return Shape::kTree[I::value];
  }
  template <class F>
  [[gnu::always_inline]] static void ForNodes(F&& f) {
    Unrolled(f, std::make_integer_sequence<int, Shape::kNodes>{});
  }
  template <class F>
  [[gnu::always_inline]] static void ForNodesBackward(F&& f) {
    Unrolled(
        [&](auto v) DEMPREF_INLINE_LAMBDA {
          f(std::integral_constant<int, Shape::kNodes - 1 - decltype(v)::value>{});
        },
        std::make_integer_sequence<int, Shape::kNodes>{});
  }
  template <class F>
  [[gnu::always_inline]] static void ForInnerNodes(F&& f) {
    Unrolled(f, std::make_integer_sequence<int, Shape::kFirstLeaf>{});
  }
  template <class F>
  [[gnu::always_inline]] static void ForLeaves(F&& f) {
    Unrolled(
        [&](auto v) DEMPREF_INLINE_LAMBDA {
          f(std::integral_constant<int, Shape::kFirstLeaf + decltype(v)::value>{});
        },
        std::make_integer_sequence<int, Shape::kNodes - Shape::kFirstLeaf>{});
  }
  template <class F>
  [[gnu::always_inline]] static void ForColumns(F&& f) {
    Unrolled(f, std::make_integer_sequence<int, Shape::kColumns>{});
  }
  template <class F>
  [[gnu::always_inline]] static void ForSubsets(F&& f) {
    Unrolled(f, std::make_integer_sequence<int, Shape::kSubsets>{});
  }
  template <class I, class F>
  [[gnu::always_inline]] static void ForSubsetsOf(I, F&& f) {
    Unrolled(
        [&](auto k) DEMPREF_INLINE_LAMBDA {
          f(std::integral_constant<int, Shape::kSubsetsOfItem[I::value][decltype(k)::value]>{});
        },
        std::make_integer_sequence<int, Shape::kSubsetsPerItem>{});
  }
};

// 1 for the lanes before the last valid row, 0 after: those lanes start from probability 0 and
// add nothing. Stored as the root's column (column 0) of `probability`.
template <class S, class Columns>
[[gnu::always_inline]] inline void StoreLaneMask(Eigen::Index valid, Columns& probability) {
  double mask[kLanes];
  for (int l = 0; l < kLanes; ++l) mask[l] = l < valid ? 1.0 : 0.0;
  for (int h = 0; h < kLanes / S::kWidth; ++h)
    probability.Store(0, h, S::Load(mask + h * S::kWidth));
}

// The block columns hold node v in column v + 1; column 0 is what the first choices' parent
// holds (probability 1, or 0 in the masked lanes; log probability 0; a weight nobody reads).
//
// P(node) = P(parent) e_item / Σ_subset e, node by node down the tree; each answer's P (a leaf)
// and Σ_nodes P(node) log(e_item / Σ_subset e) = Σ_a P(a) log P(a) go to per-lane sums.
template <class S, bool kEntropy, class Tree>
[[gnu::always_inline]] inline void TreeAccumulate(const TreeChunk& c, const Tree& tree) {
  using V = typename S::Vector;
  constexpr int kVectors = kLanes / S::kWidth;
  // Locals, so that the stores below cannot be taken to change them.
  const Eigen::Index stride = c.stride;
  const double* const relative = c.relative_rewards;
  const double* const exp_rewards = c.exp_rewards;
  const double* const inverse_sums = c.inverse_sums;
  const double* const log_sums = c.log_sums;
  double* const answer_sums = c.answer_sums;
  typename Tree::template Storage<S> block(c);
  V entropy[kVectors];
  for (int h = 0; h < kVectors; ++h) entropy[h] = S::Load(c.entropy_sums + h * S::kWidth);
  const Eigen::Index end = c.offset + c.rows;
  for (Eigen::Index row = c.offset; row < end; row += kLanes) {
    StoreLaneMask<S>(end - row, block.probability);
    tree.ForNodes([&](auto v) DEMPREF_INLINE_LAMBDA {
      const Node node = tree.node(v);
      const double* e = exp_rewards + node.item * stride + row;
      const double* inverse = inverse_sums + node.subset * stride + row;
      for (int h = 0; h < kVectors; ++h) {
        const int l = h * S::kWidth;
        const V value =
            block.probability.Load(node.parent + 1, h) * (S::Load(e + l) * S::Load(inverse + l));
        block.probability.Store(v + 1, h, value);
        if (kEntropy) {
          entropy[h] += value * (S::Load(relative + node.item * stride + row + l) -
                                 S::Load(log_sums + node.subset * stride + row + l));
        }
      }
    });
    tree.ForLeaves([&](auto v) DEMPREF_INLINE_LAMBDA {
      double* sum = answer_sums + tree.node(v).answer * kLanes;
      for (int h = 0; h < kVectors; ++h) {
        const int l = h * S::kWidth;
        S::Store(sum + l, S::Load(sum + l) + block.probability.Load(v + 1, h));
      }
    });
  }
  for (int h = 0; h < kVectors; ++h) S::Store(c.entropy_sums + h * S::kWidth, entropy[h]);
}

// Information gain's d_rewards(s, i) = Σ_a c_a ∂P(a|s)/∂r_i, c_a = log P(a|s) − log P̄(a). With
// W(node) = Σ over the answers below it of c_a P(a), ∂/∂r_i collects W(node) ([i = item] −
// [i ∈ subset] e_i / Σ_subset e) over the nodes: per item and per subset, then one pass per option
// over the subsets that hold it.
template <class S, class Tree>
[[gnu::always_inline]] inline void TreeGradient(const TreeChunk& c, const Tree& tree) {
  using V = typename S::Vector;
  constexpr int kVectors = kLanes / S::kWidth;
  const Eigen::Index stride = c.stride;
  const double* const relative = c.relative_rewards;
  const double* const exp_rewards = c.exp_rewards;
  const double* const inverse_sums = c.inverse_sums;
  const double* const log_sums = c.log_sums;
  const double* const log_mean = c.log_mean;
  typename Tree::template Storage<S> block(c);
  const V zero = {};
  const Eigen::Index end = c.offset + c.rows;
  for (int h = 0; h < kVectors; ++h) block.log_probability.Store(0, h, zero);
  for (Eigen::Index row = c.offset; row < end; row += kLanes) {
    StoreLaneMask<S>(end - row, block.probability);
    tree.ForNodes([&](auto v) DEMPREF_INLINE_LAMBDA {
      const Node node = tree.node(v);
      const double* e = exp_rewards + node.item * stride + row;
      const double* inverse = inverse_sums + node.subset * stride + row;
      const double* r = relative + node.item * stride + row;
      const double* log_sum = log_sums + node.subset * stride + row;
      for (int h = 0; h < kVectors; ++h) {
        const int l = h * S::kWidth;
        block.probability.Store(
            v + 1, h,
            block.probability.Load(node.parent + 1, h) * (S::Load(e + l) * S::Load(inverse + l)));
        block.log_probability.Store(v + 1, h,
                                    block.log_probability.Load(node.parent + 1, h) +
                                        (S::Load(r + l) - S::Load(log_sum + l)));
      }
    });
    // Leaves: W = P (log P − log P̄); inner nodes: the sum of their children, filled below.
    tree.ForInnerNodes([&](auto v) DEMPREF_INLINE_LAMBDA {
      for (int h = 0; h < kVectors; ++h) block.weight.Store(v + 1, h, zero);
    });
    tree.ForLeaves([&](auto v) DEMPREF_INLINE_LAMBDA {
      const double log_mean_a = log_mean[tree.node(v).answer];
      for (int h = 0; h < kVectors; ++h) {
        block.weight.Store(
            v + 1, h,
            block.probability.Load(v + 1, h) * (block.log_probability.Load(v + 1, h) - log_mean_a));
      }
    });
    tree.ForColumns([&](auto i) DEMPREF_INLINE_LAMBDA {
      for (int h = 0; h < kVectors; ++h) block.items.Store(i, h, zero);
    });
    tree.ForSubsets([&](auto m) DEMPREF_INLINE_LAMBDA {
      for (int h = 0; h < kVectors; ++h) block.subsets.Store(m, h, zero);
    });
    // Children after parents: walking backwards, a node's W is complete when it is reached.
    tree.ForNodesBackward([&](auto v) DEMPREF_INLINE_LAMBDA {
      const Node node = tree.node(v);
      for (int h = 0; h < kVectors; ++h) {
        const V value = block.weight.Load(v + 1, h);
        block.items.Store(node.item, h, block.items.Load(node.item, h) + value);
        block.subsets.Store(node.subset, h, block.subsets.Load(node.subset, h) + value);
        block.weight.Store(node.parent + 1, h, block.weight.Load(node.parent + 1, h) + value);
      }
    });
    tree.ForColumns([&](auto i) DEMPREF_INLINE_LAMBDA {
      const double* e = exp_rewards + i * stride + row;
      double* d = c.d_rewards + i * c.d_stride + (row - c.offset);
      for (int h = 0; h < kVectors; ++h) {
        const int l = h * S::kWidth;
        V through = zero;
        tree.ForSubsetsOf(i, [&](auto m) DEMPREF_INLINE_LAMBDA {
          through += block.subsets.Load(m, h) * S::Load(inverse_sums + m * stride + row + l);
        });
        S::Store(d + l, block.items.Load(i, h) - S::Load(e + l) * through);
      }
    });
  }
}

// Rewards r_i = β Φ_i·w over rows [begin, begin + rows) of the samples, then the tie column.
struct RewardsBlock {
  const double* samples;
  Eigen::Index sample_stride;
  Eigen::Index dim;
  const double* options;  // column-major, n x dim
  Eigen::Index option_stride;
  int num_options;
  double beta;
  bool tie;
  double tie_bias;
  double* rewards;
  Eigen::Index reward_stride;
  Eigen::Index begin;
  Eigen::Index rows;
};

// Plain loops (the compiler vectorises them for the target); the same operations in the same
// order as Eigen's r = c0 w0; r += c_j w_j.
[[gnu::always_inline]] inline void Rewards(const RewardsBlock& b) {
  const Eigen::Index rows = b.rows;
  for (int i = 0; i < b.num_options; ++i) {
    double* r = b.rewards + i * b.reward_stride + b.begin;
    const double* w = b.samples + b.begin;
    const double c0 = b.beta * b.options[i];
    for (Eigen::Index k = 0; k < rows; ++k) r[k] = c0 * w[k];
    for (Eigen::Index j = 1; j < b.dim; ++j) {
      const double* wj = b.samples + j * b.sample_stride + b.begin;
      const double c = b.beta * b.options[i + j * b.option_stride];
      for (Eigen::Index k = 0; k < rows; ++k) r[k] += c * wj[k];
    }
  }
  if (b.tie) {
    // The tie pseudo-option: β w·mean(Φ) + log ν = mean of the options' rewards + log ν.
    double* tie = b.rewards + b.num_options * b.reward_stride + b.begin;
    const double* r0 = b.rewards + b.begin;
    for (Eigen::Index k = 0; k < rows; ++k) tie[k] = r0[k];
    for (int i = 1; i < b.num_options; ++i) {
      const double* r = b.rewards + i * b.reward_stride + b.begin;
      for (Eigen::Index k = 0; k < rows; ++k) tie[k] += r[k];
    }
    const double scale = 1.0 / b.num_options;
    for (Eigen::Index k = 0; k < rows; ++k) tie[k] = tie[k] * scale + b.tie_bias;
  }
}

// The per-sample terms of one chunk: r_i − r_0, e_i = exp(r_i − r_0), and per subset 1 / Σ e and
// log Σ e, at buffer rows [offset, offset + padded); rows past `rows` get r_i − r_0 = 0.
struct PrepareBlock {
  const double* rewards;
  Eigen::Index reward_stride;
  Eigen::Index begin;
  Eigen::Index rows;
  Eigen::Index padded;
  int num_columns;
  const std::vector<std::vector<int>>* subset_members;
  double* relative_rewards;
  double* exp_rewards;
  double* inverse_sums;
  double* log_sums;  // null: not needed
  Eigen::Index stride;
  Eigen::Index offset;
};

[[gnu::always_inline]] inline void Prepare(const PrepareBlock& b) {
  const Eigen::Index rows = b.rows, padded = b.padded, stride = b.stride;
  const double* r0 = b.rewards + b.begin;
  for (Eigen::Index k = 0; k < padded; ++k) {
    b.relative_rewards[b.offset + k] = 0.0;
    b.exp_rewards[b.offset + k] = 1.0;
  }
  for (int i = 1; i < b.num_columns; ++i) {
    const double* r = b.rewards + i * b.reward_stride + b.begin;
    double* relative = b.relative_rewards + i * stride + b.offset;
    double* e = b.exp_rewards + i * stride + b.offset;
    for (Eigen::Index k = 0; k < rows; ++k) relative[k] = r[k] - r0[k];
    for (Eigen::Index k = rows; k < padded; ++k) relative[k] = 0.0;
    for (Eigen::Index k = 0; k < padded; ++k) e[k] = relative[k];
    vector_math::ExpInPlace(e, padded);
  }
  const std::vector<std::vector<int>>& subsets = *b.subset_members;
  for (size_t m = 0; m < subsets.size(); ++m) {
    const std::vector<int>& members = subsets[m];
    double* sum = b.inverse_sums + static_cast<Eigen::Index>(m) * stride + b.offset;
    const double* first = b.exp_rewards + members[0] * stride + b.offset;
    for (Eigen::Index k = 0; k < padded; ++k) sum[k] = first[k];
    for (size_t j = 1; j < members.size(); ++j) {
      const double* e = b.exp_rewards + members[j] * stride + b.offset;
      for (Eigen::Index k = 0; k < padded; ++k) sum[k] += e[k];
    }
    if (b.log_sums != nullptr) {
      double* log_sum = b.log_sums + static_cast<Eigen::Index>(m) * stride + b.offset;
      for (Eigen::Index k = 0; k < padded; ++k) log_sum[k] = sum[k];
      vector_math::LogInPlace(log_sum, padded);
    }
    for (Eigen::Index k = 0; k < padded; ++k) sum[k] = 1.0 / sum[k];
  }
}

// One kernel per tree shape: the compiled shapes with vectors S, else the run-time tree with
// vectors G. (With AVX-512, the run-time tree keeps AVX2's vectors: its per-node columns go
// through memory, and 64-byte loads and stores of them made the 5-option gradient 1.2x slower.)
template <class S, class G, bool kEntropy>
[[gnu::always_inline]] inline void TreeAccumulateAnyShape(const TreeChunk& c) {
  using Kernel = QueryObjective::TreeKernel;
  switch (c.kernel) {
    case Kernel::kTwoChoices:
      return TreeAccumulate<S, kEntropy>(c, CompiledTree<TwoChoices>{});
    case Kernel::kThreeChoices:
      return TreeAccumulate<S, kEntropy>(c, CompiledTree<ThreeChoices>{});
    case Kernel::kRankingOfThree:
      return TreeAccumulate<S, kEntropy>(c, CompiledTree<RankingOfThree>{});
    case Kernel::kGeneral:
      break;
  }
  TreeAccumulate<G, kEntropy>(c, RuntimeTree(c));
}
template <class S, class G>
[[gnu::always_inline]] inline void TreeGradientAnyShape(const TreeChunk& c) {
  using Kernel = QueryObjective::TreeKernel;
  switch (c.kernel) {
    case Kernel::kTwoChoices:
      return TreeGradient<S>(c, CompiledTree<TwoChoices>{});
    case Kernel::kThreeChoices:
      return TreeGradient<S>(c, CompiledTree<ThreeChoices>{});
    case Kernel::kRankingOfThree:
      return TreeGradient<S>(c, CompiledTree<RankingOfThree>{});
    case Kernel::kGeneral:
      break;
  }
  TreeGradient<G>(c, RuntimeTree(c));
}

void RewardsBaseline(const RewardsBlock& b) { Rewards(b); }
void PrepareBaseline(const PrepareBlock& b) { Prepare(b); }
void TreeAccumulateBaseline(const TreeChunk& c, bool entropy) {
  if (entropy) {
    TreeAccumulateAnyShape<TwoWide, TwoWide, true>(c);
  } else {
    TreeAccumulateAnyShape<TwoWide, TwoWide, false>(c);
  }
}
void TreeGradientBaseline(const TreeChunk& c) { TreeGradientAnyShape<TwoWide, TwoWide>(c); }

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define DEMPREF_HAVE_X86_KERNELS 1
// The same kernels compiled for AVX2 (4 doubles a vector instead of SSE2's 2) and for AVX-512
// (8: a whole block in one register, the chunk loops 512 bits wide). No FMA (fp-contract is off
// for this file: AVX-512 has FMA), so every lane computes exactly what the baseline computes.
#define DEMPREF_AVX2 gnu::target("avx2")
#if defined(__clang__)
#define DEMPREF_AVX512 gnu::target("avx512f")  // clang's target attribute takes no vector width
#else
#define DEMPREF_AVX512 gnu::target("avx512f,prefer-vector-width=512")
#endif
[[DEMPREF_AVX2]] void TreeAccumulateAvx2(const TreeChunk& c, bool entropy) {
  if (entropy) {
    TreeAccumulateAnyShape<FourWide, FourWide, true>(c);
  } else {
    TreeAccumulateAnyShape<FourWide, FourWide, false>(c);
  }
}
[[DEMPREF_AVX2]] void TreeGradientAvx2(const TreeChunk& c) {
  TreeGradientAnyShape<FourWide, FourWide>(c);
}
[[DEMPREF_AVX2]] void RewardsAvx2(const RewardsBlock& b) { Rewards(b); }
[[DEMPREF_AVX2]] void PrepareAvx2(const PrepareBlock& b) { Prepare(b); }
[[DEMPREF_AVX512]] void TreeAccumulateAvx512(const TreeChunk& c, bool entropy) {
  if (entropy) {
    TreeAccumulateAnyShape<EightWide, FourWide, true>(c);
  } else {
    TreeAccumulateAnyShape<EightWide, FourWide, false>(c);
  }
}
[[DEMPREF_AVX512]] void TreeGradientAvx512(const TreeChunk& c) {
  TreeGradientAnyShape<EightWide, FourWide>(c);
}
[[DEMPREF_AVX512]] void RewardsAvx512(const RewardsBlock& b) { Rewards(b); }
[[DEMPREF_AVX512]] void PrepareAvx512(const PrepareBlock& b) { Prepare(b); }
#endif

// The compiled shape whose tables are exactly the objective's, if any.
template <class Shape>
bool IsShape(const std::vector<Node>& nodes, const std::vector<unsigned>& subsets,
             const std::vector<std::vector<int>>& subsets_of_item) {
  if (nodes.size() != Shape::kNodes || subsets.size() != Shape::kSubsets ||
      subsets_of_item.size() != Shape::kColumns) {
    return false;
  }
  for (int v = 0; v < Shape::kNodes; ++v) {
    const Node& a = nodes[v];
    const Node& b = Shape::kTree[v];
    if (a.parent != b.parent || a.item != b.item || a.subset != b.subset || a.answer != b.answer)
      return false;
  }
  for (int m = 0; m < Shape::kSubsets; ++m) {
    if (subsets[m] != Shape::kSubsetMasks[m]) return false;
  }
  for (int i = 0; i < Shape::kColumns; ++i) {
    const std::vector<int>& actual = subsets_of_item[i];
    if (!std::equal(actual.begin(), actual.end(), Shape::kSubsetsOfItem[i],
                    Shape::kSubsetsOfItem[i] + Shape::kSubsetsPerItem)) {
      return false;
    }
  }
  return true;
}

QueryObjective::TreeKernel CompiledKernelFor(const std::vector<Node>& nodes,
                                             const std::vector<unsigned>& subsets,
                                             const std::vector<std::vector<int>>& subsets_of_item) {
  using Kernel = QueryObjective::TreeKernel;
  if (IsShape<TwoChoices>(nodes, subsets, subsets_of_item)) return Kernel::kTwoChoices;
  if (IsShape<ThreeChoices>(nodes, subsets, subsets_of_item)) return Kernel::kThreeChoices;
  if (IsShape<RankingOfThree>(nodes, subsets, subsets_of_item)) return Kernel::kRankingOfThree;
  return Kernel::kGeneral;
}

}  // namespace

std::string ToString(ObjectiveKind kind) {
  switch (kind) {
    case ObjectiveKind::kVolumeRemoval:
      return "volume_removal";
    case ObjectiveKind::kInformationGain:
      return "information_gain";
  }
  return "unknown";
}

ObjectiveKind ObjectiveKindFromString(const std::string& text) {
  if (text == "volume_removal") return ObjectiveKind::kVolumeRemoval;
  if (text == "information_gain") return ObjectiveKind::kInformationGain;
  throw std::invalid_argument("unknown objective kind \"" + text +
                              "\" (expected volume_removal or information_gain)");
}

QueryObjective::QueryObjective(ObjectiveKind kind, AnswerModel model, double beta, int num_options,
                               const Eigen::MatrixXd* samples)
    : kind_(kind), model_(model), beta_(beta), num_options_(num_options), samples_(samples) {
  if (samples_ == nullptr) throw std::invalid_argument("QueryObjective: samples must not be null");
  if (samples_->rows() < 1 || samples_->cols() < 1) {
    throw std::invalid_argument("QueryObjective: samples are " +
                                ShapeText(samples_->rows(), samples_->cols()) +
                                ", need at least one sample of at least one feature");
  }
  if (!samples_->allFinite())
    throw std::invalid_argument("QueryObjective: samples hold a non-finite value");
  max_sample_norm_ = samples_->rowwise().norm().maxCoeff();
  if (!std::isfinite(beta_) || beta_ < 0.0) {
    throw std::invalid_argument("QueryObjective: beta must be finite and >= 0, got " +
                                std::to_string(beta_));
  }
  ValidateNumOptions(model_, num_options_, "QueryObjective");
  if (kind_ == ObjectiveKind::kInformationGain && StrictModel(model_) == AnswerModel::kApproxPair) {
    throw std::invalid_argument(
        "QueryObjective: information_gain needs a normalised answer model "
        "(pick_best, pick_best_weak or ranking); " +
        ToString(model_) + "'s min(1, exp(·)) probabilities do not sum to 1");
  }
  if (Avx2Available()) kernels_ = Kernels::kAvx2;
  if (Avx512Available()) kernels_ = Kernels::kAvx512;
  answers_ = AllAnswers(model_, num_options_);
  chunk_rows_ = kMaxChunkRows;
  num_columns_ = num_options_;
  if (StrictModel(model_) == AnswerModel::kApproxPair) return;
  // A weak pick-best query is a pick-best query over n + 1 choices: the tie is a pseudo-option
  // whose features are the options' mean and whose reward carries log ν.
  const bool weak = model_ == AnswerModel::kPickBestWeak;
  num_columns_ = weak ? num_options_ + 1 : num_options_;
  column_bias_ = Eigen::VectorXd::Zero(num_columns_);
  if (weak) column_bias_[num_options_] = std::log(kAboutTheSameWeight);

  std::map<unsigned, int> subset_index;
  auto index_of = [&](unsigned mask) {
    auto found = subset_index.find(mask);
    if (found != subset_index.end()) return found->second;
    const int index = static_cast<int>(subsets_.size());
    subsets_.push_back(mask);
    subset_index.emplace(mask, index);
    return index;
  };
  const unsigned all_options = (1u << num_columns_) - 1u;
  steps_per_answer_ = model_ == AnswerModel::kRanking ? num_columns_ - 1 : 1;
  for (const Answer& answer : answers_) {
    unsigned remaining = all_options;
    for (int k = 0; k < steps_per_answer_; ++k) {
      const int item = answer[k] == kAboutTheSame ? num_options_ : answer[k];
      steps_.push_back({item, index_of(remaining)});
      remaining &= ~(1u << item);
    }
  }
  subset_members_.resize(subsets_.size());
  subsets_of_item_.resize(num_columns_);
  for (size_t m = 0; m < subsets_.size(); ++m) {
    for (int i = 0; i < num_columns_; ++i) {
      if (subsets_[m] & (1u << i)) {
        subset_members_[m].push_back(i);
        subsets_of_item_[i].push_back(static_cast<int>(m));
      }
    }
  }
  // The tree of shared prefixes, level by level so that parents come first.
  std::map<std::pair<int, int>, int> child_index;  // (parent, item) -> node
  std::vector<int> answer_node(answers_.size(), -1);
  for (int k = 0; k < steps_per_answer_; ++k) {
    for (size_t a = 0; a < answers_.size(); ++a) {
      const Step& step = steps_[a * steps_per_answer_ + k];
      const auto key = std::make_pair(answer_node[a], step.item);
      auto found = child_index.find(key);
      if (found == child_index.end()) {
        found = child_index.emplace(key, static_cast<int>(nodes_.size())).first;
        nodes_.push_back({answer_node[a], step.item, step.subset, -1});
      }
      answer_node[a] = found->second;
    }
  }
  for (size_t a = 0; a < answers_.size(); ++a) nodes_[answer_node[a]].answer = static_cast<int>(a);
  const Eigen::Index widest = std::max<Eigen::Index>(num_columns_, subsets_.size());
  chunk_rows_ = std::clamp(kChunkBudget / widest, kMinChunkRows, kMaxChunkRows) / kLanes * kLanes;
  tree_kernel_ = CompiledKernelFor(nodes_, subsets_, subsets_of_item_);
}

bool QueryObjective::Avx2Available() {
#ifdef DEMPREF_HAVE_X86_KERNELS
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

bool QueryObjective::Avx512Available() {
#ifdef DEMPREF_HAVE_X86_KERNELS
  return __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

void QueryObjective::set_general_tree_kernel() { tree_kernel_ = TreeKernel::kGeneral; }

void QueryObjective::set_kernels(Kernels kernels) {
  if (kernels == Kernels::kAvx2 && !Avx2Available())
    throw std::invalid_argument("QueryObjective: this CPU has no AVX2");
  if (kernels == Kernels::kAvx512 && !Avx512Available())
    throw std::invalid_argument("QueryObjective: this CPU has no AVX-512");
  kernels_ = kernels;
}

int QueryObjective::feature_dim() const { return static_cast<int>(samples_->cols()); }

bool QueryObjective::ChunkIsSafe(const ObjectiveWorkspace& ws, Eigen::Index begin,
                                 Eigen::Index rows) const {
  if (force_exact_) return false;
  const auto reference = ws.rewards.col(0).segment(begin, rows).array();
  for (int i = 1; i < num_columns_; ++i) {
    // Written so that a NaN fails the test.
    if (!((ws.rewards.col(i).segment(begin, rows).array() - reference).abs().maxCoeff() <=
          kSafeSpread)) {
      return false;
    }
  }
  return true;
}

void QueryObjective::PrepareChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                  Eigen::Index offset, bool need_logs) const {
  // Relative to option 0 (saves one exp per sample); |r_i − r_0| <= kSafeSpread keeps every sum
  // within [exp(−600), n exp(600)] and every factor e_i / sum <= 1. Rows past `rows`, up to a
  // whole block, get r_i − r_0 = 0 so that the kernels' masked lanes stay finite.
  PrepareBlock b{};
  b.rewards = ws.rewards.data();
  b.reward_stride = ws.rewards.rows();
  b.begin = begin;
  b.rows = rows;
  b.padded = RoundUpToLanes(rows);
  b.num_columns = num_columns_;
  b.subset_members = &subset_members_;
  b.relative_rewards = ws.relative_rewards.data();
  b.exp_rewards = ws.exp_rewards.data();
  b.inverse_sums = ws.inverse_sums.data();
  b.log_sums = need_logs ? ws.log_sums.data() : nullptr;
  b.stride = ws.exp_rewards.rows();
  b.offset = offset;
#ifdef DEMPREF_HAVE_X86_KERNELS
  if (kernels_ == Kernels::kAvx512) return PrepareAvx512(b);
  if (kernels_ == Kernels::kAvx2) return PrepareAvx2(b);
#endif
  PrepareBaseline(b);
}

void QueryObjective::TreeAccumulateChunk(ObjectiveWorkspace& ws, Eigen::Index offset,
                                         Eigen::Index rows, bool entropy) const {
  TreeChunk c{};
  c.kernel = tree_kernel_;
  c.nodes = nodes_.data();
  c.num_nodes = static_cast<int>(nodes_.size());
  c.first_leaf = static_cast<int>(nodes_.size() - answers_.size());
  c.num_columns = num_columns_;
  c.num_subsets = static_cast<int>(subsets_.size());
  c.subsets_of_item = &subsets_of_item_;
  c.relative_rewards = ws.relative_rewards.data();
  c.exp_rewards = ws.exp_rewards.data();
  c.inverse_sums = ws.inverse_sums.data();
  c.log_sums = entropy ? ws.log_sums.data() : nullptr;
  c.stride = ws.exp_rewards.rows();
  c.offset = offset;
  c.rows = rows;
  c.node_probability = ws.node_probability.data();
  c.answer_sums = ws.answer_lane_sums.data();
  c.entropy_sums = ws.entropy_lane_sums.data();
#ifdef DEMPREF_HAVE_X86_KERNELS
  if (kernels_ == Kernels::kAvx512) return TreeAccumulateAvx512(c, entropy);
  if (kernels_ == Kernels::kAvx2) return TreeAccumulateAvx2(c, entropy);
#endif
  TreeAccumulateBaseline(c, entropy);
}

void QueryObjective::TreeGradientChunk(ObjectiveWorkspace& ws, Eigen::Index offset,
                                       Eigen::Index rows) const {
  TreeChunk c{};
  c.kernel = tree_kernel_;
  c.nodes = nodes_.data();
  c.num_nodes = static_cast<int>(nodes_.size());
  c.first_leaf = static_cast<int>(nodes_.size() - answers_.size());
  c.num_columns = num_columns_;
  c.num_subsets = static_cast<int>(subsets_.size());
  c.subsets_of_item = &subsets_of_item_;
  c.relative_rewards = ws.relative_rewards.data();
  c.exp_rewards = ws.exp_rewards.data();
  c.inverse_sums = ws.inverse_sums.data();
  c.log_sums = ws.log_sums.data();
  c.stride = ws.exp_rewards.rows();
  c.offset = offset;
  c.rows = rows;
  c.node_probability = ws.node_probability.data();
  c.node_log_probability = ws.node_log_probability.data();
  c.node_weight = ws.node_weight.data();
  c.item_weights = ws.block_item_weights.data();
  c.subset_weights = ws.block_subset_weights.data();
  c.log_mean = ws.log_mean_probabilities.data();
  c.d_rewards = ws.d_rewards.data();
  c.d_stride = ws.d_rewards.rows();
#ifdef DEMPREF_HAVE_X86_KERNELS
  if (kernels_ == Kernels::kAvx512) return TreeGradientAvx512(c);
  if (kernels_ == Kernels::kAvx2) return TreeGradientAvx2(c);
#endif
  TreeGradientBaseline(c);
}

void QueryObjective::SampleLogSums(ObjectiveWorkspace& ws, Eigen::Index sample) const {
  for (size_t m = 0; m < subsets_.size(); ++m) {
    double top = -std::numeric_limits<double>::infinity();
    for (int i : subset_members_[m]) top = std::max(top, ws.rewards(sample, i));
    double sum = 0.0;
    for (int i : subset_members_[m]) sum += std::exp(ws.rewards(sample, i) - top);
    ws.sample_log_sums[m] = top + std::log(sum);
  }
}

double QueryObjective::SampleLogProbability(const ObjectiveWorkspace& ws, Eigen::Index sample,
                                            int answer) const {
  const Step* step = &steps_[static_cast<size_t>(answer) * steps_per_answer_];
  double log_p = 0.0;
  for (int k = 0; k < steps_per_answer_; ++k) {
    log_p += ws.rewards(sample, step[k].item) - ws.sample_log_sums[step[k].subset];
  }
  return log_p;
}

void QueryObjective::AccumulateChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin,
                                          Eigen::Index rows, double* sum_p_log_p) const {
  const int num_answers = static_cast<int>(answers_.size());
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index sample = begin + r;
    SampleLogSums(ws, sample);
    for (int a = 0; a < num_answers; ++a) {
      const double log_p = SampleLogProbability(ws, sample, a);
      const double p = std::exp(log_p);
      ws.mean_probabilities[a] += p;
      if (sum_p_log_p != nullptr) *sum_p_log_p += p * log_p;
    }
  }
}

// Volume removal: d_rewards(s, i) = ∂P(a*|s)/∂r_i for the minimising answer a*. ∂P(a)/∂r_i =
// P(a) Σ_k ([i = item_k] − [i ∈ subset_k] e_i / Σ_{subset_k} e): the weight P(a) is collected per
// item and per subset, and each option then needs one pass over the subsets that hold it.
void QueryObjective::GradientChunk(ObjectiveWorkspace& ws, Eigen::Index offset, Eigen::Index rows,
                                   int best_answer) const {
  ws.item_weights.topRows(rows).setZero();
  ws.subset_weights.topRows(rows).setZero();
  const Step* step = &steps_[static_cast<size_t>(best_answer) * steps_per_answer_];
  auto weight = ws.answer_probability.head(rows).array();
  weight = ws.exp_rewards.col(step[0].item).segment(offset, rows).array() *
           ws.inverse_sums.col(step[0].subset).segment(offset, rows).array();
  for (int k = 1; k < steps_per_answer_; ++k) {
    weight *= ws.exp_rewards.col(step[k].item).segment(offset, rows).array() *
              ws.inverse_sums.col(step[k].subset).segment(offset, rows).array();
  }
  for (int k = 0; k < steps_per_answer_; ++k) {
    ws.item_weights.col(step[k].item).head(rows).array() += weight;
    ws.subset_weights.col(step[k].subset).head(rows).array() += weight;
  }
  auto through_subsets = ws.answer_log_probability.head(rows).array();
  for (int i = 0; i < num_columns_; ++i) {
    const std::vector<int>& subsets = subsets_of_item_[i];
    through_subsets = ws.subset_weights.col(subsets[0]).head(rows).array() *
                      ws.inverse_sums.col(subsets[0]).segment(offset, rows).array();
    for (size_t j = 1; j < subsets.size(); ++j) {
      through_subsets += ws.subset_weights.col(subsets[j]).head(rows).array() *
                         ws.inverse_sums.col(subsets[j]).segment(offset, rows).array();
    }
    ws.d_rewards.col(i).head(rows).array() =
        ws.item_weights.col(i).head(rows).array() -
        ws.exp_rewards.col(i).segment(offset, rows).array() * through_subsets;
  }
}

void QueryObjective::GradientChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin,
                                        Eigen::Index rows, int best_answer) const {
  const bool information_gain = best_answer < 0;
  const int first = information_gain ? 0 : best_answer;
  const int last = information_gain ? static_cast<int>(answers_.size()) - 1 : best_answer;
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index sample = begin + r;
    SampleLogSums(ws, sample);
    ws.sample_item_weights.setZero();
    ws.sample_subset_weights.setZero();
    for (int a = first; a <= last; ++a) {
      if (information_gain && !(ws.mean_probabilities[a] > 0.0)) continue;
      const double log_p = SampleLogProbability(ws, sample, a);
      double weight = std::exp(log_p);
      if (information_gain) weight *= log_p - ws.log_mean_probabilities[a];
      const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
      for (int k = 0; k < steps_per_answer_; ++k) {
        ws.sample_item_weights[step[k].item] += weight;
        ws.sample_subset_weights[step[k].subset] += weight;
      }
    }
    for (int i = 0; i < num_columns_; ++i) {
      double through_subsets = 0.0;
      for (int m : subsets_of_item_[i]) {
        through_subsets +=
            ws.sample_subset_weights[m] * std::exp(ws.rewards(sample, i) - ws.sample_log_sums[m]);
      }
      ws.d_rewards(r, i) = ws.sample_item_weights[i] - through_subsets;
    }
  }
}

void QueryObjective::RewardsChunk(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                  ObjectiveWorkspace& ws, Eigen::Index begin,
                                  Eigen::Index rows) const {
  // By hand rather than one GEMM: the chunk of samples is read once, and stays in L1.
  RewardsBlock b{};
  b.samples = samples_->data();
  b.sample_stride = samples_->rows();
  b.dim = samples_->cols();
  b.options = options.data();
  b.option_stride = options.outerStride();
  b.num_options = num_options_;
  b.beta = beta_;
  b.tie = num_columns_ > num_options_;
  b.tie_bias = b.tie ? column_bias_[num_options_] : 0.0;
  b.rewards = ws.rewards.data();
  b.reward_stride = ws.rewards.rows();
  b.begin = begin;
  b.rows = rows;
#ifdef DEMPREF_HAVE_X86_KERNELS
  if (kernels_ == Kernels::kAvx512) return RewardsAvx512(b);
  if (kernels_ == Kernels::kAvx2) return RewardsAvx2(b);
#endif
  RewardsBaseline(b);
}

void QueryObjective::AddGradientChunk(ObjectiveWorkspace& ws, Eigen::Index begin,
                                      Eigen::Index rows) const {
  const Eigen::MatrixXd& samples = *samples_;
  for (Eigen::Index j = 0; j < samples.cols(); ++j) {
    const auto w = samples.col(j).segment(begin, rows);
    for (int i = 0; i < num_options_; ++i)
      ws.gradient_sum(i, j) += ws.d_rewards.col(i).head(rows).dot(w);
  }
}

double QueryObjective::EvaluateApproxPair(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                          ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const {
  // P(pick 0 | w) = min(1, exp(β(r_0 − r_1))), P(pick 1 | w) = min(1, exp(β(r_1 − r_0))); the
  // flat side (P = 1) has zero derivative. Per chunk: d = r_0 − r_1, P_a = exp(min(0, ±d)).
  const Eigen::MatrixXd& samples = *samples_;
  const Eigen::Index num_samples = samples.rows();
  const Eigen::Index chunk = chunk_rows_;
  const double count = static_cast<double>(num_samples);
  // approx_pair_weak: "about the same" never removes the least volume, since its mean probability
  // ν / (2 cosh(d/2) + ν) <= 1/3 while max(P̄_0, P̄_1) >= 1/2 (one of P_0, P_1 is 1 for every w):
  // its value and gradient are approx_pair's.
  ws.rewards.resize(num_samples, 2);
  ws.exp_rewards.resize(num_samples, 2);
  ws.mean_probabilities.setZero(2);
  for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
    const Eigen::Index rows = std::min(chunk, num_samples - begin);
    RewardsChunk(options, ws, begin, rows);
    const auto difference =
        (ws.rewards.col(0).segment(begin, rows) - ws.rewards.col(1).segment(begin, rows)).array();
    auto p0 = ws.exp_rewards.col(0).segment(begin, rows);
    auto p1 = ws.exp_rewards.col(1).segment(begin, rows);
    // Clamped at −700: below it exp is 0 to double precision anyway, and the fast exp needs it.
    p0.array() = difference.min(0.0).max(-700.0);
    p1.array() = (-difference).min(0.0).max(-700.0);
    vector_math::ExpInPlace(p0.data(), rows);
    vector_math::ExpInPlace(p1.data(), rows);
    ws.mean_probabilities[0] += p0.sum();
    ws.mean_probabilities[1] += p1.sum();
  }
  ws.mean_probabilities /= count;
  const int best = ws.mean_probabilities[1] > ws.mean_probabilities[0] ? 1 : 0;
  const double value = 1.0 - ws.mean_probabilities[best];
  if (gradient != nullptr) {
    const int other = 1 - best;
    ws.d_rewards.resize(chunk, 2);
    ws.gradient_sum.setZero(2, samples.cols());
    for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
      const Eigen::Index rows = std::min(chunk, num_samples - begin);
      const auto p = ws.exp_rewards.col(best).segment(begin, rows).array();
      // P < 1 exactly where the exponential side is active.
      ws.d_rewards.col(best).head(rows).array() = (p < 1.0).select(p, 0.0);
      ws.d_rewards.col(other).head(rows) = -ws.d_rewards.col(best).head(rows);
      AddGradientChunk(ws, begin, rows);
    }
    *gradient = ws.gradient_sum * (-beta_ / count);
  }
  return value;
}

double QueryObjective::Evaluate(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const {
  const Eigen::MatrixXd& samples = *samples_;
  if (options.rows() != num_options_ || options.cols() != samples.cols()) {
    throw std::invalid_argument("QueryObjective::Evaluate: options are " +
                                ShapeText(options.rows(), options.cols()) + ", expected " +
                                ShapeText(num_options_, samples.cols()) +
                                " (one row of features per option)");
  }
  if (!options.allFinite()) {
    throw std::invalid_argument("QueryObjective::Evaluate: options hold a non-finite value");
  }
  // |β w·Φ_i| <= β max‖w‖ ‖Φ_i‖: refuse what could overflow rather than return NaN.
  if (!(beta_ * max_sample_norm_ * options.rowwise().norm().maxCoeff() < kMaxReward)) {
    throw std::invalid_argument(
        "QueryObjective::Evaluate: options too large (β w·Φ could overflow)");
  }
  const Eigen::Index num_samples = samples.rows();
  if (StrictModel(model_) == AnswerModel::kApproxPair)
    return EvaluateApproxPair(options, ws, gradient);
  ws.rewards.resize(num_samples, num_columns_);

  const Eigen::Index num_answers = static_cast<Eigen::Index>(answers_.size());
  const Eigen::Index num_subsets = static_cast<Eigen::Index>(subsets_.size());
  const Eigen::Index chunk = chunk_rows_;
  const Eigen::Index num_chunks = (num_samples + chunk - 1) / chunk;
  const bool information_gain = kind_ == ObjectiveKind::kInformationGain;
  const bool need_gradient = gradient != nullptr;
  // Keep the per-sample terms from the value pass for the gradient pass when they fit.
  const Eigen::Index per_sample = 2 * num_columns_ + (information_gain ? 2 : 1) * num_subsets;
  const bool stored = need_gradient && num_samples * per_sample <= max_stored_doubles_;
  const Eigen::Index buffer_rows = BufferRows(stored ? num_samples : chunk);
  const Eigen::Index num_nodes = static_cast<Eigen::Index>(nodes_.size());
  ws.relative_rewards.resize(buffer_rows, num_columns_);
  ws.exp_rewards.resize(buffer_rows, num_columns_);
  ws.inverse_sums.resize(buffer_rows, num_subsets);
  ws.log_sums.resize(information_gain ? buffer_rows : 0, information_gain ? num_subsets : 0);
  ws.item_weights.resize(chunk, num_columns_);
  ws.subset_weights.resize(chunk, num_subsets);
  ws.answer_probability.resize(chunk);
  ws.answer_log_probability.resize(chunk);
  ws.mean_probabilities.setZero(num_answers);
  ws.log_mean_probabilities.setZero(num_answers);
  ws.sample_log_sums.resize(num_subsets);
  ws.sample_item_weights.resize(num_columns_);
  ws.sample_subset_weights.resize(num_subsets);
  ws.chunk_is_fast.resize(static_cast<size_t>(num_chunks));
  ws.node_probability.resize(kLanes, num_nodes + 1);
  ws.node_log_probability.resize(kLanes, information_gain ? num_nodes + 1 : 0);
  ws.node_weight.resize(kLanes, information_gain ? num_nodes + 1 : 0);
  ws.block_item_weights.resize(kLanes, num_columns_);
  ws.block_subset_weights.resize(kLanes, num_subsets);
  ws.answer_lane_sums.setZero(kLanes, num_answers);
  ws.entropy_lane_sums.setZero(kLanes);

  double sum_p_log_p = 0.0;
  double* entropy_sum = information_gain ? &sum_p_log_p : nullptr;
  for (Eigen::Index c = 0; c < num_chunks; ++c) {
    const Eigen::Index begin = c * chunk;
    const Eigen::Index rows = std::min(chunk, num_samples - begin);
    const Eigen::Index offset = stored ? begin : 0;
    RewardsChunk(options, ws, begin, rows);
    const bool fast = ChunkIsSafe(ws, begin, rows);
    ws.chunk_is_fast[c] = fast ? 1 : 0;
    if (fast) {
      PrepareChunk(ws, begin, rows, offset, information_gain);
      TreeAccumulateChunk(ws, offset, rows, information_gain);
    } else {
      AccumulateChunkExact(ws, begin, rows, entropy_sum);
    }
  }
  // Lane sums last, in a fixed order: the same result for every instruction set.
  for (Eigen::Index a = 0; a < num_answers; ++a) {
    for (int l = 0; l < kLanes; ++l) ws.mean_probabilities[a] += ws.answer_lane_sums(l, a);
  }
  for (int l = 0; l < kLanes; ++l) sum_p_log_p += ws.entropy_lane_sums[l];
  const double count = static_cast<double>(num_samples);
  ws.mean_probabilities /= count;

  int best = -1;
  double value = 0.0;
  if (information_gain) {
    // I = H(P̄) − (1/S) Σ_s H(P(·|s)).
    double entropy = 0.0;
    for (Eigen::Index a = 0; a < num_answers; ++a) {
      const double p = ws.mean_probabilities[a];
      ws.log_mean_probabilities[a] = p > 0.0 ? std::log(p) : 0.0;
      entropy -= p > 0.0 ? p * ws.log_mean_probabilities[a] : 0.0;
    }
    value = entropy + sum_p_log_p / count;
  } else {
    // The first answer with the largest mean probability removes the least volume.
    best = 0;
    for (Eigen::Index a = 1; a < num_answers; ++a) {
      if (ws.mean_probabilities[a] > ws.mean_probabilities[best]) best = static_cast<int>(a);
    }
    value = 1.0 - ws.mean_probabilities[best];
  }

  if (need_gradient) {
    ws.d_rewards.resize(chunk, num_columns_);
    ws.gradient_sum.setZero(num_options_, samples.cols());
    for (Eigen::Index c = 0; c < num_chunks; ++c) {
      const Eigen::Index begin = c * chunk;
      const Eigen::Index rows = std::min(chunk, num_samples - begin);
      const Eigen::Index offset = stored ? begin : 0;
      if (ws.chunk_is_fast[c]) {
        if (!stored) PrepareChunk(ws, begin, rows, offset, information_gain);
        if (information_gain) {
          TreeGradientChunk(ws, offset, rows);
        } else {
          GradientChunk(ws, offset, rows, best);
        }
      } else {
        GradientChunkExact(ws, begin, rows, best);
      }
      if (num_columns_ > num_options_) {
        // The tie's reward is the mean of the options': each option gets 1/n of its derivative.
        const auto tie = ws.d_rewards.col(num_options_).head(rows);
        for (int i = 0; i < num_options_; ++i)
          ws.d_rewards.col(i).head(rows) += tie * (1.0 / num_options_);
      }
      AddGradientChunk(ws, begin, rows);
    }
    *gradient = ws.gradient_sum * ((information_gain ? beta_ : -beta_) / count);
  }
  return value;
}

}  // namespace dempref
