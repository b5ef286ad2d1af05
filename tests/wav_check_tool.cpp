// liebeam_wav_check FILE: reads a WAV with liebeam::read_wav and prints
// "sample_rate channels frames peak"; exit 1 if unreadable, the channels
// differ in length or a sample is not finite (used by cli_audio.cmake).
#include <cmath>
#include <cstdio>
#include <exception>

#include "liebeam/audio.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: liebeam_wav_check FILE.wav\n");
    return 2;
  }
  try {
    const liebeam::WavData w = liebeam::read_wav(argv[1]);
    const std::size_t frames = w.channels.empty() ? 0 : w.channels[0].size();
    double peak = 0;
    for (const auto& ch : w.channels) {
      if (ch.size() != frames) {
        std::fprintf(stderr, "%s: channels of different lengths\n", argv[1]);
        return 1;
      }
      for (double x : ch) {
        if (!std::isfinite(x)) {
          std::fprintf(stderr, "%s: non-finite sample\n", argv[1]);
          return 1;
        }
        peak = std::max(peak, std::abs(x));
      }
    }
    std::printf("%d %zu %zu %.17g\n", w.sample_rate, w.channels.size(), frames, peak);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
