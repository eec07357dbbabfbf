// PNG images through libpng: readPng decodes any colour type and bit depth to 8-bit RGB,
// writePng encodes 8-bit RGB in memory and writes the file atomically. libpng reports errors by
// longjmp; only trivially destructible locals live in the frames it unwinds.
#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

constexpr png_uint_32 kMaxPngSide = 1u << 15;

struct PngContext {
  const uint8_t* data = nullptr;
  std::size_t size = 0;
  std::size_t pos = 0;
  bool ran_out = false;
  bool header_done = false;
  char message[256] = {};
  std::string* out = nullptr;  // writer only
};

void pngError(png_structp png, png_const_charp msg) {
  auto* ctx = static_cast<PngContext*>(png_get_error_ptr(png));
  if (ctx) std::snprintf(ctx->message, sizeof ctx->message, "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}

void pngWarning(png_structp, png_const_charp) {}

void pngRead(png_structp png, png_bytep dst, png_size_t length) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  if (length > ctx->size - ctx->pos) {
    ctx->ran_out = true;
    png_error(png, "unexpected end of data");
  }
  std::memcpy(dst, ctx->data + ctx->pos, length);
  ctx->pos += length;
}

void pngWrite(png_structp png, png_bytep src, png_size_t length) {
  auto* ctx = static_cast<PngContext*>(png_get_io_ptr(png));
  ctx->out->append(reinterpret_cast<const char*>(src), length);
}

void pngFlush(png_structp) {}

enum class DecodeStage { kOk, kHeaderError, kDataError, kTooLarge, kBadLayout };

// Reads the header, sets the transformations to 8-bit RGB, sizes `pixels` and `rows`
// (both owned by the caller, so longjmp skips no destructor) and decodes.
DecodeStage decodePng(png_structp png, png_infop info, PngContext& ctx, std::vector<uint8_t>& pixels,
                      std::vector<png_bytep>& rows, png_uint_32& width, png_uint_32& height) {
  if (setjmp(png_jmpbuf(png))) return ctx.header_done ? DecodeStage::kDataError : DecodeStage::kHeaderError;
  png_set_read_fn(png, &ctx, pngRead);
  png_set_user_limits(png, 0x7fffffffu, 0x7fffffffu);
  png_read_info(png, info);
  width = png_get_image_width(png, info);
  height = png_get_image_height(png, info);
  if (width == 0 || height == 0 || width > kMaxPngSide || height > kMaxPngSide) return DecodeStage::kTooLarge;
  const int color_type = png_get_color_type(png, info);
  const int bit_depth = png_get_bit_depth(png, info);
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (bit_depth == 16) {
#ifdef PNG_READ_SCALE_16_TO_8_SUPPORTED
    png_set_scale_16(png);
#else
    png_set_strip_16(png);
#endif
  }
  png_set_strip_alpha(png);  // also drops the alpha that a palette tRNS expands to
  if (color_type == PNG_COLOR_TYPE_GRAY || color_type == PNG_COLOR_TYPE_GRAY_ALPHA) png_set_gray_to_rgb(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  if (png_get_rowbytes(png, info) != static_cast<png_size_t>(width) * 3) return DecodeStage::kBadLayout;
  ctx.header_done = true;
  pixels.resize(static_cast<std::size_t>(width) * height * 3);
  rows.resize(height);
  for (png_uint_32 y = 0; y < height; ++y) rows[y] = pixels.data() + static_cast<std::size_t>(y) * width * 3;
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  return DecodeStage::kOk;
}

bool encodePng(png_structp png, png_infop info, const Image& image, std::vector<png_bytep>& rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  return true;
}

}  // namespace

Result<Image> readPng(const std::string& path) {
  Result<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  const std::string& data = *bytes;
  if (data.empty()) return Status(ErrorCode::kEmptyFile, path + ": empty file (0 bytes)");
  if (data.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(data.data()), 0, 8) != 0) {
    if (data.size() < 8 && png_sig_cmp(reinterpret_cast<png_const_bytep>(data.data()), 0, data.size()) == 0)
      return Status(ErrorCode::kTruncated, path + ": PNG signature cut off after " + std::to_string(data.size()) +
                                               " bytes");
    return Status(ErrorCode::kBadHeader, path + ": not a PNG file (bad signature)");
  }

  PngContext ctx;
  ctx.data = reinterpret_cast<const uint8_t*>(data.data());
  ctx.size = data.size();
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &ctx, pngError, pngWarning);
  if (!png) return Status(ErrorCode::kFileRead, path + ": cannot create PNG reader");
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return Status(ErrorCode::kFileRead, path + ": cannot create PNG reader");
  }
  std::vector<uint8_t> pixels;
  std::vector<png_bytep> rows;
  png_uint_32 width = 0;
  png_uint_32 height = 0;
  const DecodeStage stage = decodePng(png, info, ctx, pixels, rows, width, height);
  png_destroy_read_struct(&png, &info, nullptr);

  switch (stage) {
    case DecodeStage::kOk: break;
    case DecodeStage::kTooLarge:
      return Status(ErrorCode::kUnsupported, path + ": PNG size " + std::to_string(width) + "x" +
                                                 std::to_string(height) + " is outside 1.." +
                                                 std::to_string(kMaxPngSide) + " per side");
    case DecodeStage::kBadLayout:
      return Status(ErrorCode::kUnsupported, path + ": PNG layout cannot be converted to 8-bit RGB");
    case DecodeStage::kHeaderError:
    case DecodeStage::kDataError: {
      const std::string where = stage == DecodeStage::kHeaderError ? "header" : "image data";
      if (ctx.ran_out)
        return Status(ErrorCode::kTruncated, path + ": PNG truncated in the " + where + " (file has " +
                                                 std::to_string(data.size()) + " bytes)");
      return Status(stage == DecodeStage::kHeaderError ? ErrorCode::kBadHeader : ErrorCode::kBadToken,
                    path + ": corrupt PNG " + where + ": " + ctx.message);
    }
  }
  Image image;
  image.width = static_cast<int>(width);
  image.height = static_cast<int>(height);
  image.rgb = std::move(pixels);
  return image;
}

Status writePng(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.width > static_cast<int>(kMaxPngSide) ||
      image.height > static_cast<int>(kMaxPngSide))
    return Status(ErrorCode::kInvalidArgument, path + ": cannot write a " + std::to_string(image.width) + "x" +
                                                   std::to_string(image.height) + " PNG");
  if (image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    return Status(ErrorCode::kInvalidArgument, path + ": image has " + std::to_string(image.rgb.size()) +
                                                   " bytes, expected width*height*3");
  std::string encoded;
  PngContext ctx;
  ctx.out = &encoded;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &ctx, pngError, pngWarning);
  if (!png) return Status(ErrorCode::kFileWrite, path + ": cannot create PNG writer");
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return Status(ErrorCode::kFileWrite, path + ": cannot create PNG writer");
  }
  png_set_write_fn(png, &ctx, pngWrite, pngFlush);
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  auto* base = const_cast<png_bytep>(image.rgb.data());
  for (int y = 0; y < image.height; ++y) rows[y] = base + static_cast<std::size_t>(y) * image.width * 3;
  const bool ok = encodePng(png, info, image, rows);
  png_destroy_write_struct(&png, &info);
  if (!ok) return Status(ErrorCode::kFileWrite, path + ": PNG encoding failed: " + ctx.message);
  return writeFileAtomic(path, encoded);
}

}  // namespace surfelwave
