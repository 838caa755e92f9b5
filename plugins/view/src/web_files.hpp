// The page's files (plugins/view/web), compiled into the plugin by plugins/view/embed_web.cmake:
// URL path -> content type and body. "/" is index.html.
#pragma once

#include <rgbdflow/view/foxglove_server.hpp>

#include <map>
#include <string>

namespace rgbdflow::view {

std::map<std::string, StaticFile> web_files();

}  // namespace rgbdflow::view
