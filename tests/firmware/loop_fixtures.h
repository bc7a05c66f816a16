#pragma once
// Test fixtures for the loop tests: a deterministic Tracker double (a "face" is any frame whose mean
// luma is above a threshold, so the replay camera's black_at injection makes it lose and re-find the
// face), a recording Sink, and a small synthetic .y4m clip. Fixtures only: never linked into facetd.

#include <chrono>
#include <fstream>
#include <pthread.h>
#include <sched.h>

#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "facet/output/sink.h"
#include "facet/tracker/tracker.h"

namespace facet::test {

// A mono y4m clip of `frames` frames, 64×48, each a flat grey level that varies with the index.
inline std::string write_clip(const std::string& dir, int frames) {
  std::string path = dir + "/clip.y4m";
  std::ofstream out(path, std::ios::binary);
  out << "YUV4MPEG2 W64 H48 F30:1 Cmono\n";
  std::string plane(64 * 48, '\0');
  for (int i = 0; i < frames; ++i) {
    out << "FRAME\n";
    std::fill(plane.begin(), plane.end(), char(100 + (i % 50)));
    out.write(plane.data(), std::streamsize(plane.size()));
  }
  return path;
}

class FakeTracker final : public tracker::Tracker {
 public:
  struct Shared {
    std::mutex mu;
    std::vector<uint64_t> seqs;  // frames tracked, in order
    int resets = 0;
    // The tracking thread's scheduling as the first track() saw it (the loop's realtime options).
    int policy = -1, priority = -1;
    cpu_set_t affinity{};
  };
  FakeTracker(Shared* shared, std::chrono::milliseconds cost) : shared_(shared), cost_(cost) {}

  Result<tracker::TrackResult> track(const hal::Frame& frame) override {
    if (frame.luma.empty()) return fail(EINVAL, "fake tracker: empty frame");
    if (cost_.count() > 0) std::this_thread::sleep_for(cost_);
    uint64_t sum = 0;
    for (int y = 0; y < frame.luma.height; ++y) {
      for (int x = 0; x < frame.luma.width; ++x) sum += frame.luma.at(x, y);
    }
    double mean = double(sum) / (frame.luma.width * frame.luma.height);
    tracker::TrackResult r;
    r.seq = frame.sequence;
    r.capture_ns = frame.capture_ns;
    r.frame_width = frame.luma.width;
    r.frame_height = frame.luma.height;
    bool face = mean > 20;
    r.faces_seen = face ? 1 : 0;
    r.state = face ? tracker::TrackState::kTracking
                   : (was_tracking_ ? tracker::TrackState::kLost : tracker::TrackState::kSearching);
    r.confidence = face ? 0.9f : 0.0f;
    r.rotation = {0, 1, 0, 0};
    r.blendshapes[24] = float(mean / 255.0);  // jawOpen follows the grey level
    was_tracking_ = face || (was_tracking_ && r.state == tracker::TrackState::kLost);
    std::lock_guard<std::mutex> lock(shared_->mu);
    if (shared_->seqs.empty()) {
      sched_param sp{};
      pthread_getschedparam(pthread_self(), &shared_->policy, &sp);
      shared_->priority = sp.sched_priority;
      pthread_getaffinity_np(pthread_self(), sizeof shared_->affinity, &shared_->affinity);
    }
    shared_->seqs.push_back(frame.sequence);
    return r;
  }
  void reset() override {
    was_tracking_ = false;
    std::lock_guard<std::mutex> lock(shared_->mu);
    ++shared_->resets;
  }

 private:
  Shared* shared_;
  std::chrono::milliseconds cost_;
  bool was_tracking_ = false;
};

class RecordingSink final : public output::Sink {
 public:
  struct Shared {
    std::mutex mu;
    std::vector<uint64_t> seqs;
    bool opened = false, closed = false;
    bool frames_present = true;
    std::vector<size_t> recenters;  // how many results had been published at each recenter()
  };
  RecordingSink(std::string name, Shared* shared, std::chrono::milliseconds cost)
      : name_(std::move(name)), shared_(shared), cost_(cost) {}
  std::string_view name() const override { return name_; }
  Result<void> open() override {
    std::lock_guard<std::mutex> lock(shared_->mu);
    shared_->opened = true;
    return {};
  }
  Result<void> publish(const tracker::TrackResult& r, const hal::FramePtr& frame) override {
    if (cost_.count() > 0) std::this_thread::sleep_for(cost_);
    std::lock_guard<std::mutex> lock(shared_->mu);
    shared_->seqs.push_back(r.seq);
    shared_->frames_present = shared_->frames_present && frame && frame->sequence == r.seq;
    ++counters_.published;
    return {};
  }
  void close() override {
    std::lock_guard<std::mutex> lock(shared_->mu);
    shared_->closed = true;
  }
  void recenter() override {
    std::lock_guard<std::mutex> lock(shared_->mu);
    shared_->recenters.push_back(shared_->seqs.size());
  }
  output::SinkCounters counters() const override { return counters_; }

 private:
  std::string name_;
  Shared* shared_;
  std::chrono::milliseconds cost_;
  output::SinkCounters counters_;
};

}  // namespace facet::test
