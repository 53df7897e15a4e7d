// Files written so that a crash never leaves a half-written file under the final name.
#pragma once

#include <string>
#include <vector>

namespace stria {

// Writes `bytes` to `path` atomically: to "<path>.tmp" first, fsync, then rename over `path`, then fsync the
// folder. Throws InputError naming the path when any step fails (disk full, no permission).
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// Reads a whole file. Throws InputError naming the path when it cannot be opened or read.
std::string ReadFile(const std::string& path);

// Creates `path` and its parents. Throws InputError when it exists and is not a folder, or cannot be made.
void MakeDirectories(const std::string& path);

// `target` expressed relative to the folder `base` (both may be relative to the working directory), using
// "../" where needed: the form sessions store for frames kept outside their folder.
std::string RelativePath(const std::string& target, const std::string& base);

// The regular files in `folder` whose names end with one of `extensions` (".png", compared case-insensitively),
// sorted by name. Throws InputError when the folder cannot be read.
std::vector<std::string> ListFiles(const std::string& folder, const std::vector<std::string>& extensions);

}  // namespace stria
