/// @file
/// Safe output files: written to a temporary file beside the target, flushed, then renamed, so an
/// interrupted or failed run never leaves a partial file; an existing file is kept unless
/// `overwrite` is set.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace axisid {

/// Writes `content` to `path` atomically. Throws InputError when `path` exists and `overwrite`
/// is false (message names the file and suggests --force), or when the file cannot be written.
void write_file_atomic(const std::filesystem::path& path, std::string_view content,
                       bool overwrite);

/// Reads a whole file as bytes. Throws InputError naming the file when it cannot be opened.
std::string read_file(const std::filesystem::path& path);

/// Lower-case hexadecimal SHA-256 of a byte string (for provenance records).
std::string sha256_hex(std::string_view bytes);

}  // namespace axisid
