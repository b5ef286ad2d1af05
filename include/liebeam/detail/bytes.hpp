#pragma once
/// @file bytes.hpp
/// The byte streams of a checkpoint (Integrator::checkpoint, Observer
/// save/load): numbers as their bytes (doubles bit for bit), vectors with
/// their length. A reader that runs out of bytes, or meets a length that
/// does not match what it restores into, throws std::runtime_error: a
/// checkpoint of another run or a cut file is refused, never half-read.

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "liebeam/se3.hpp"

namespace liebeam::detail {

class ByteWriter {
 public:
  template <typename T>
    requires std::is_arithmetic_v<T>
  void put(T x) {
    bytes_.append(reinterpret_cast<const char*>(&x), sizeof x);
  }
  template <typename Derived>
  void put(const Eigen::MatrixBase<Derived>& m) {
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      for (Eigen::Index i = 0; i < m.rows(); ++i) put(static_cast<double>(m(i, j)));
  }
  void put(const Se3& g) {
    put(g.R);
    put(g.r);
  }
  void put(const std::string& s) {
    put(static_cast<std::uint64_t>(s.size()));
    bytes_ += s;
  }
  template <typename T>
  void put(const std::vector<T>& v) {
    put(static_cast<std::uint64_t>(v.size()));
    for (const T& x : v) put(x);
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  explicit ByteReader(std::string_view bytes) : bytes_(bytes) {}

  template <typename T>
    requires std::is_arithmetic_v<T>
  void get(T* x) {
    need(sizeof *x);
    std::memcpy(x, bytes_.data() + at_, sizeof *x);
    at_ += sizeof *x;
  }
  template <typename Derived>
  void get(Eigen::MatrixBase<Derived>* m) {
    for (Eigen::Index j = 0; j < m->cols(); ++j)
      for (Eigen::Index i = 0; i < m->rows(); ++i) {
        double x;
        get(&x);
        m->derived()(i, j) = x;
      }
  }
  void get(Se3* g) {
    get(&g->R);
    get(&g->r);
  }
  void get(std::string* s) {
    std::uint64_t n;
    get(&n);
    need(n);
    s->assign(bytes_.data() + at_, n);
    at_ += n;
  }
  /// Reads a vector of the length it was written with (any, when `v` is
  /// empty); a non-empty `v` of another length is a mismatch.
  template <typename T>
  void get(std::vector<T>* v) {
    std::uint64_t n;
    get(&n);
    if (!v->empty() && n != v->size())
      throw std::runtime_error("checkpoint: a list of " + std::to_string(n) + " entries where " +
                               std::to_string(v->size()) + " were expected (another model?)");
    need(n);  // at least a byte per entry: a corrupt length cannot allocate wildly
    v->resize(n);
    for (T& x : *v) get(&x);
  }
  bool done() const { return at_ == bytes_.size(); }

 private:
  void need(std::size_t n) const {
    if (n > bytes_.size() - at_) throw std::runtime_error("checkpoint: truncated");
  }
  std::string_view bytes_;
  std::size_t at_ = 0;
};

}  // namespace liebeam::detail
