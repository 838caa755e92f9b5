// rgbdflow/export.hpp: symbol visibility of the core library's public API. Plugins are built with
// hidden visibility; everything they use from librgbdflow is marked RGBDFLOW_API.
#pragma once
#define RGBDFLOW_API __attribute__((visibility("default")))
#define RGBDFLOW_HIDDEN __attribute__((visibility("hidden")))
