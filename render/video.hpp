#pragma once
// H.264 MP4 video (x264 at a fixed frame rate), made one of two ways:
// - in this process, by libavcodec and libavformat loaded on first use (the default when they
//   load: render/detail/libav_encoder.hpp). Frames are converted here to yuv420p (odd sizes padded
//   with black to even, as the program's pad filter did);
// - by the `ffmpeg` program: raw frames (yuv420p; rgb24 for odd sizes) go down a pipe to a child
//   process (posix_spawn). ffmpeg's own messages go to "<path>.log" while it runs; their last
//   lines end up in error(), and the log is removed when it is over.
//
// The file appears at its final path only when close() succeeds: it is written under a hidden
// temporary name beside it (".<name>.part.mp4"), renamed at the end. An encoder missing or
// failing, or a frame of the wrong size, is reported through error() (never a crash; a dead pipe
// does not raise SIGPIPE in the caller).
#include <cstdint>
#include <memory>
#include <string>
#include <sys/types.h>
#include <vector>

#include "render/image.hpp"

namespace cargotwin::render {
namespace detail {
class LibavEncoder;
}

enum class VideoEncoder {
  automatic,  // in this process when libavcodec/libavformat load, else the ffmpeg program (the
              // environment's CARGOTWIN_VIDEO_ENCODER=library or program chooses instead)
  library,    // in this process only (an error when the libraries cannot be loaded)
  program,    // the ffmpeg program only
};

struct VideoOptions {
  int fps = 30;                    // frames per second of the output, > 0
  int crf = 20;                    // x264 quality (0 lossless .. 51 worst)
  std::string preset = "veryfast"; // x264 speed/size trade-off
  std::string ffmpeg = "ffmpeg";   // the program: a name looked up in PATH, or a path
  // x264's threads; 0: ffmpeg's choice, by the machine's cores. The output depends on the number
  // of threads, so a fixed number gives the same file on any machine (and for a short clip made
  // beside other runs, one thread costs less CPU than several)
  int threads = 0;
  VideoEncoder encoder = VideoEncoder::automatic;
};

// RGB8 to planar YUV 4:2:0 (BT.601, limited range; Y plane, then Cb, then Cr), as the video's
// frames go to ffmpeg; width and height must be even
void to_yuv420p(const Image& img, std::vector<std::uint8_t>& out);

// to_yuv420p for a sequence of frames of one size: only the 2x2 blocks whose pixels differ from
// the last frame's are converted again (each block's bytes depend on its four pixels alone, so the
// result is to_yuv420p's; tested). A video's consecutive frames differ in a few places.
class Yuv420pSequence {
 public:
  const std::vector<std::uint8_t>& convert(const Image& img);

 private:
  Image last_;
  std::vector<std::uint8_t> yuv_;
};

class VideoWriter {
 public:
  VideoWriter();
  ~VideoWriter();  // an open writer is closed (finished) here; errors are then dropped
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // start encoding width x height frames (odd sizes are padded to even); false + error() on
  // failure, e.g. "cannot start 'ffmpeg': not found in PATH (install it: apt-get install ffmpeg)"
  bool open(const std::string& path, int width, int height, const VideoOptions& opts = {});
  // one frame; it must be width x height. false + error() when the encoder failed or the size is wrong
  bool write(const Image& frame);
  // write() in two halves, so that several threads can convert frames while one writes them in
  // order: the bytes a frame is encoded from (yuv420p, or rgb24 for odd sizes to the program; empty
  // when its size is wrong), made by any thread once the writer is open; then those bytes sent
  // (seq, when given: the converting thread's own sequence, for frames in their order)
  bool convert(const Image& frame, std::vector<std::uint8_t>& out, Yuv420pSequence* seq = nullptr) const;
  bool write_converted(const std::vector<std::uint8_t>& bytes);
  // finish the stream (wait for ffmpeg) and move the file into place; false + error() on failure
  bool close();
  // stop without producing a file (the temporary file is removed)
  void abort();

  bool is_open() const { return pid_ > 0 || lib_ != nullptr; }
  // the way this open video is being made (library or program)
  VideoEncoder encoder() const { return lib_ ? VideoEncoder::library : VideoEncoder::program; }
  int frames() const { return frames_; }
  const std::string& error() const { return error_; }
  // whether the program can be started at all (runs `ffmpeg -version` once per program and PATH
  // in a process, ~0.1 s: the answer is kept, and a process forked later inherits it)
  static bool ffmpeg_available(const std::string& ffmpeg = "ffmpeg");
  // whether the in-process encoder loads (the libraries are loaded by the first call, ~50 ms, and
  // stay: a process forked later has them); why not into *why
  static bool library_available(std::string* why = nullptr);
  // whether open() with these options can work at all (the library loaded, or the program found)
  static bool available(const VideoOptions& opts = {});

 private:
  bool fail(const std::string& why);
  int wait_child();  // exit status, or -1

  std::string path_, tmp_, log_;
  int width_ = 0, height_ = 0, frames_ = 0;
  int fd_ = -1;      // the pipe's write end
  bool yuv_ = false; // frames are encoded from yuv420p (even sizes, or the library), else rgb24
  int enc_w_ = 0, enc_h_ = 0;  // the encoded size: width and height, padded to even for the library
  std::unique_ptr<detail::LibavEncoder> lib_;  // the in-process encoder, when that is the way
  Yuv420pSequence seq_;  // write()'s frames, since open()
  pid_t pid_ = -1;
  std::string error_;
};

}  // namespace cargotwin::render
