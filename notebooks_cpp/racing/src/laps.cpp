#include "ccmkit/racing/laps.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "ccmkit/racing/costs.hpp"

namespace ccmkit::racing {

void LapTimer::reset(double t, const Vec<double, 7>& x) {
  started_ = true;
  t_prev_ = t;
  p_prev_ = Eigen::Vector2d(x(0), x(1));
  s_prev_ = track_->project(p_prev_).s;
  progress_ = 0;
  total_crashes_ = 0;
  laps_.clear();
  cur_ = LapRecord{};
  cur_.index = 1;
  cur_.start_time = t;
  speed_sum_ = speed_sq_sum_ = 0;
}

void LapTimer::close_lap(double t_end, double dist_part) {
  cur_.time = t_end - cur_.start_time;
  cur_.distance += dist_part;
  if (cur_.samples > 0) {
    const double n = static_cast<double>(cur_.samples);
    cur_.mean_speed = speed_sum_ / n;
    cur_.speed_std = std::sqrt(std::max(0.0, speed_sq_sum_ / n - cur_.mean_speed * cur_.mean_speed));
  }
  laps_.push_back(cur_);
  LapRecord next;
  next.index = cur_.index + 1;
  next.start_time = t_end;
  cur_ = next;
  speed_sum_ = speed_sq_sum_ = 0;
}

void LapTimer::update(double t, const Vec<double, 7>& x, bool crashed, bool teleported) {
  if (!started_) throw std::logic_error("LapTimer::update called before reset()");
  if (!(t > t_prev_))
    throw std::invalid_argument("LapTimer::update: time must increase, got " + std::to_string(t) + " after " + std::to_string(t_prev_));
  const Eigen::Vector2d p(x(0), x(1));
  const Track::Projection proj = teleported ? track_->project(p) : track_->project_near(p, s_prev_, 10.0);
  const double ds = track_->delta_s(s_prev_, proj.s);
  const double step_dist = teleported ? 0.0 : (p - p_prev_).norm();
  const double new_progress = progress_ + ds;

  // Lap boundaries crossed by this sample (normally none or one).
  double consumed = 0;  // fraction of the step already assigned to closed laps
  while (new_progress >= static_cast<double>(cur_.index) * track_->length() && new_progress > progress_) {
    const double boundary = static_cast<double>(cur_.index) * track_->length();
    const double frac = std::clamp((boundary - progress_) / (new_progress - progress_), 0.0, 1.0);
    close_lap(t_prev_ + frac * (t - t_prev_), (frac - consumed) * step_dist);
    consumed = frac;
  }
  cur_.distance += (1.0 - consumed) * step_dist;

  const double speed = std::hypot(x(4), x(5));
  speed_sum_ += speed;
  speed_sq_sum_ += speed * speed;
  cur_.samples += 1;
  cur_.top_speed = std::max(cur_.top_speed, speed);
  cur_.max_slip = std::max(cur_.max_slip, std::abs(autorally_slip<double>(x)));
  if (crashed) {
    cur_.crashes += 1;
    total_crashes_ += 1;
  }
  progress_ = new_progress;
  s_prev_ = proj.s;
  p_prev_ = p;
  t_prev_ = t;
}

}  // namespace ccmkit::racing
