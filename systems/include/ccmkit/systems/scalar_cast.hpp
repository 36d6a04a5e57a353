#pragma once
// scalar_cast<T>(x): the same object in scalar T, one spelling for every kind of object a user
// composes (a double set-up run by the float GPU controllers, a float model checked against its
// double reference):
//  - arithmetic values: static_cast<T>;
//  - Eigen matrices and vectors: x.cast<T>();
//  - every other type: its member x.cast<T>(), defined next to the type's fields (systems,
//    DiscretizedSystem, the costs, the feedback types and the settings of rmppi/), so that a new
//    field is added to the cast where it is declared.
// Host code (a cast is a set-up step, not a rollout step).

#include <type_traits>

#include <Eigen/Core>

namespace ccmkit {

template <class X, class T>
concept ScalarCastable = requires(const X& x) { x.template cast<T>(); };

template <class T, class X>
  requires std::is_arithmetic_v<X> || std::is_base_of_v<Eigen::EigenBase<X>, X> || ScalarCastable<X, T>
auto scalar_cast(const X& x) {
  if constexpr (std::is_arithmetic_v<X>) {
    return static_cast<T>(x);
  } else if constexpr (std::is_base_of_v<Eigen::EigenBase<X>, X>) {
    return x.template cast<T>().eval();
  } else {
    return x.template cast<T>();
  }
}

}  // namespace ccmkit
