#pragma once
// A what-if's clip (serve/whatif.hpp), made in a fresh process. A child fork()ed off `serve` cannot
// render: Mesa's worker threads of the parent do not exist in it, and its first GL call waits for
// them forever (seen: a futex wait inside libOSMesa). So the child writes the scenes of its clip,
// one SceneView a JSON line, and runs `cargotwin serve --render-clip SCENES.jsonl CLIP.mp4`
// (the same program, exec'd: a process of its own), which renders them (render/, the overview
// camera with the HUD, no shadows) and encodes them with ffmpeg (render/video.hpp).
//
// inputs : SceneViews (any thread; no lock); a scenes file written by scene_line().
// outputs: CLIP.mp4 at clip_fps; exit status 0, 1 (rendering or encoding failed), 2 (a bad scenes
//          file: the message names the line and the key), each with a line on stderr saying why.
#include <string>

#include <nlohmann/json.hpp>

#include "sim/scene.hpp"

namespace cargotwin::serve {

struct ClipFormat {
  int width = 480, height = 270;
  int fps = 10;
};

// one line of a scenes file (with its newline)
std::string scene_line(const sim::SceneView& s);
// the inverse; throws std::invalid_argument naming the key that is missing or of the wrong type
sim::SceneView scene_from_json(const nlohmann::json& j);

// `serve --render-clip`: renders every scene of the file into the clip; the exit status above
int render_clip(const std::string& scenes_path, const std::string& mp4_path, const ClipFormat& f = {});

}  // namespace cargotwin::serve
