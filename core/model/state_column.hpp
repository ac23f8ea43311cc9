// A per-item state column (contact history, bond state) stored in double or in float
// (DESIGN §6: `[simulation] precision = "float"` keeps positions, velocities and the force sums
// in double and stores the per-pair and per-bond state in float, the type its kernels compute
// in). Reads give double; writes round to the stored type. One of the two vectors holds the
// column, the other is empty.
#pragma once

#include <cstddef>
#include <span>
#include <utility>

#include "core/model/aligned.hpp"
#include "kernels/views.hpp"

namespace fracdem::core {

class StateColumn {
 public:
  using value_type = double;  // what a read gives

  // A reference to one entry: assigning rounds to the stored type.
  class Ref {
   public:
    Ref(StateColumn& c, std::size_t k) : c_(c), k_(k) {}
    operator double() const { return std::as_const(c_)[k_]; }
    Ref& operator=(double v) {
      c_.set(k_, v);
      return *this;
    }
    Ref& operator=(const Ref& o) { return *this = static_cast<double>(o); }

   private:
    StateColumn& c_;
    std::size_t k_;
  };

  StateColumn() = default;
  explicit StateColumn(std::size_t n) : d_(n, 0.0) {}  // double zeros

  bool single() const { return single_; }
  std::size_t size() const { return single_ ? f_.size() : d_.size(); }
  bool empty() const { return size() == 0; }
  double operator[](std::size_t k) const { return single_ ? double{f_[k]} : d_[k]; }
  Ref operator[](std::size_t k) { return {*this, k}; }
  Ref back() { return {*this, size() - 1}; }
  void set(std::size_t k, double v) {
    if (single_)
      f_[k] = static_cast<float>(v);
    else
      d_[k] = v;
  }
  void resize(std::size_t n, double v = 0.0) {
    if (single_)
      f_.resize(n, static_cast<float>(v));
    else
      d_.resize(n, v);
  }
  void push_back(double v) { single_ ? f_.push_back(static_cast<float>(v)) : d_.push_back(v); }
  void fill(double v) {
    for (std::size_t k = 0; k < size(); ++k) set(k, v);
  }
  // With `stored`, n entries (those it holds kept, new ones 0); else none and no memory: how a
  // list stores a state column only when its law has that state.
  void store_if(bool stored, std::size_t n) {
    if (stored)
      resize(n, 0.0);
    else
      release();
  }
  // Empties the column and returns its memory.
  void release() {
    AlignedVector<double>().swap(d_);
    AlignedVector<float>().swap(f_);
  }
  // Converts the stored entries to float (rounded to nearest) or to double (exact).
  void set_single(bool single) {
    if (single == single_) return;
    if (single) {
      f_.assign(d_.begin(), d_.end());  // rounds each entry to the nearest float
      AlignedVector<double>().swap(d_);
    } else {
      d_.assign(f_.begin(), f_.end());
      AlignedVector<float>().swap(f_);
    }
    single_ = single;
  }
  // The entries widened to double, or `len` zeros when the column is empty.
  AlignedVector<double> widened(std::size_t len) const {
    if (empty()) return AlignedVector<double>(len, 0.0);
    if (!single_) return d_;
    return AlignedVector<double>(f_.begin(), f_.end());
  }
  // The stored vector (double or float), for list operations that move entries as they are.
  template <class F>
  void visit(F&& f) {
    if (single_)
      f(f_);
    else
      f(d_);
  }
  template <class F>
  void visit(F&& f) const {
    if (single_)
      f(f_);
    else
      f(d_);
  }
  AlignedVector<double>& doubles() { return d_; }  // the column in double mode
  const AlignedVector<double>& doubles() const { return d_; }
  const AlignedVector<float>& floats() const { return f_; }
  // Heap bytes the column holds.
  std::size_t bytes() const {
    return d_.capacity() * sizeof(double) + f_.capacity() * sizeof(float);
  }
  kernels::StateSpan view() { return {d_, f_}; }

 private:
  AlignedVector<double> d_;
  AlignedVector<float> f_;
  bool single_ = false;
};

}  // namespace fracdem::core
