// Loss curves drawn with OpenCV (lines and its Hershey font), into a cv::Mat
// whose channels are RGB (the drawing functions do not care about the order),
// and the parser of the tools' losses.csv.
#include "pina_ceres/io/loss_plot.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

// "a,b,,c" -> {"a", "b", "", "c"}.
std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  std::string field;
  while (std::getline(stream, field, ',')) fields.push_back(field);
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

double ParseNumber(const std::string& field,
                   const std::string& source,
                   int line,
                   const std::string& column) {
  char* end = nullptr;
  const double value = std::strtod(field.c_str(), &end);
  PINA_INPUT_CHECK(!field.empty() && end == field.c_str() + field.size(),
                   source,
                   ":",
                   line,
                   ": the ",
                   column,
                   " '",
                   field,
                   "' is not a number");
  return value;
}

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = 0.42;
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrid(225, 225, 225);

cv::Size TextSize(const std::string& text) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, kFontScale, 1, &baseline);
}

// `text` with its lower-left corner at `origin`.
void DrawText(cv::Mat* image, const std::string& text, cv::Point origin) {
  cv::putText(*image, text, origin, kFont, kFontScale, kBlack, 1, cv::LINE_AA);
}

// Multiples of a step of 1, 2 or 5 x 10^k in [lo, hi], about `target` of
// them.
std::vector<double> Ticks(double lo, double hi, int target) {
  const double raw = (hi - lo) / target;
  const double decade = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * decade;
  for (double factor : {1.0, 2.0, 5.0}) {
    if (factor * decade >= raw) {
      step = factor * decade;
      break;
    }
  }
  std::vector<double> ticks;
  for (double k = std::ceil(lo / step); k * step <= hi + 1e-9 * step; ++k) {
    ticks.push_back(k * step);
  }
  return ticks;
}

std::string FormatNumber(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.3g", value);
  return text;
}

// [lo, hi] of `values`, widened when it is (nearly) a single value.
std::pair<double, double> Range(const std::vector<double>& values,
                                double padding_fraction) {
  double lo = *std::min_element(values.begin(), values.end());
  double hi = *std::max_element(values.begin(), values.end());
  if (hi - lo < 1e-9 * std::max(1.0, std::abs(hi))) {
    lo -= 0.5;
    hi += 0.5;
  }
  const double padding = padding_fraction * (hi - lo);
  return {lo - padding, hi + padding};
}

}  // namespace

std::vector<LossSeries> ParseLossesCsv(const std::string& text,
                                       const std::string& source) {
  std::vector<std::string> lines;
  {
    std::stringstream stream(text);
    std::string line;
    while (std::getline(stream, line)) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      lines.push_back(line);
    }
  }
  PINA_INPUT_CHECK(!lines.empty() && !lines[0].empty(),
                   source,
                   ": no header line (expected e.g. "
                   "'stage,round,iteration,seconds,loss')");
  const std::vector<std::string> header = SplitFields(lines[0]);
  const auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    PINA_INPUT_CHECK(it != header.end(),
                     source,
                     ": no '",
                     name,
                     "' column in the header '",
                     lines[0],
                     "'");
    return static_cast<int>(it - header.begin());
  };
  const int stage_column = column("stage");
  const int seconds_column = column("seconds");
  const int loss_column = column("loss");
  const std::set<std::string> bookkeeping = {
      "stage", "round", "iteration", "seconds", "loss", "gradient_norm"};

  std::vector<LossSeries> series;
  std::map<std::string, size_t> index;
  const auto add = [&](const std::string& name, LossPoint point) {
    const auto [it, inserted] = index.emplace(name, series.size());
    if (inserted) series.push_back(LossSeries{name, {}});
    series[it->second].points.push_back(point);
  };
  for (size_t l = 1; l < lines.size(); ++l) {
    if (lines[l].empty()) continue;
    const int line_number = static_cast<int>(l) + 1;
    const std::vector<std::string> fields = SplitFields(lines[l]);
    PINA_INPUT_CHECK(fields.size() == header.size(),
                     source,
                     ":",
                     line_number,
                     ": ",
                     fields.size(),
                     " fields, the header has ",
                     header.size());
    const std::string& stage = fields[stage_column];
    const double seconds =
        ParseNumber(fields[seconds_column], source, line_number, "seconds");
    add(stage,
        {seconds,
         ParseNumber(fields[loss_column], source, line_number, "loss")});
    for (size_t c = 0; c < header.size(); ++c) {
      if (bookkeeping.count(header[c]) || fields[c].empty()) continue;
      add(stage + " " + header[c],
          {seconds, ParseNumber(fields[c], source, line_number, header[c])});
    }
  }
  return series;
}

std::vector<LossSeries> ReadLossesCsv(const std::string& path) {
  return ParseLossesCsv(ReadFileToString(path), path);
}

std::array<uint8_t, 3> LossPlotColor(int index) {
  // Matplotlib's "tab10" without its grey (text is grey where antialiased).
  static const std::array<uint8_t, 3> kPalette[] = {{31, 119, 180},
                                                    {255, 127, 14},
                                                    {44, 160, 44},
                                                    {214, 39, 40},
                                                    {148, 103, 189},
                                                    {140, 86, 75},
                                                    {227, 119, 194},
                                                    {188, 189, 34},
                                                    {23, 190, 207}};
  constexpr int kSize = sizeof(kPalette) / sizeof(kPalette[0]);
  CHECK_GE(index, 0);
  return kPalette[index % kSize];
}

Image<uint8_t> RenderLossPlot(const std::vector<LossSeries>& series,
                              const LossPlotOptions& options) {
  CHECK_GE(options.width, 240);
  CHECK_GE(options.height, 160);
  const int width = options.width;
  const int height = options.height;
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(255, 255, 255));

  // The points that can be shown, as (seconds, log10 value), in time order;
  // the series without any are left out of the plot and the legend.
  struct Curve {
    std::string name;
    cv::Scalar color;
    std::vector<std::pair<double, double>> points;
  };
  std::vector<Curve> curves;
  std::vector<double> xs, ys;
  for (size_t s = 0; s < series.size(); ++s) {
    const std::array<uint8_t, 3> rgb = LossPlotColor(static_cast<int>(s));
    Curve curve{series[s].name, cv::Scalar(rgb[0], rgb[1], rgb[2]), {}};
    for (const LossPoint& point : series[s].points) {
      if (!std::isfinite(point.seconds) || !std::isfinite(point.value) ||
          point.value <= 0) {
        continue;
      }
      curve.points.emplace_back(point.seconds, std::log10(point.value));
      xs.push_back(point.seconds);
      ys.push_back(curve.points.back().second);
    }
    if (curve.points.empty()) continue;
    std::stable_sort(
        curve.points.begin(),
        curve.points.end(),
        [](const auto& a, const auto& b) { return a.first < b.first; });
    curves.push_back(std::move(curve));
  }
  const bool has_data = !curves.empty();

  // Ticks and their labels (y: the loss at log10 value t, 10^t).
  const std::pair<double, double> x_range =
      has_data ? Range(xs, 0.0) : std::pair(0.0, 1.0);
  const std::pair<double, double> y_range =
      has_data ? Range(ys, 0.05) : std::pair(0.0, 1.0);
  const double x_lo = x_range.first, x_hi = x_range.second;
  const double y_lo = y_range.first, y_hi = y_range.second;
  std::vector<double> x_ticks, y_ticks;
  std::vector<std::string> y_labels;
  int y_label_width = 0;
  if (has_data) {
    x_ticks = Ticks(x_lo, x_hi, 6);
    y_ticks = Ticks(y_lo, y_hi, 6);
    for (double tick : y_ticks) {
      y_labels.push_back(FormatNumber(std::pow(10.0, tick)));
      y_label_width = std::max(y_label_width, TextSize(y_labels.back()).width);
    }
  }
  // The legend's width: a colour swatch and the longest name, at most a
  // third of the image.
  int legend_width = 0;
  for (const Curve& curve : curves) {
    legend_width = std::max(legend_width, 34 + TextSize(curve.name).width);
  }
  legend_width = std::min(legend_width, width / 3);

  const int text_height = TextSize("0").height;
  const int left = std::max(40, y_label_width + 12);
  const int right = width - 12 - legend_width;
  const int top = 2 * text_height + 12;
  const int bottom = height - 2 * text_height - 20;
  const auto to_pixel = [&](double x, double y) {
    return cv::Point(
        static_cast<int>(
            std::lround(left + (x - x_lo) / (x_hi - x_lo) * (right - left))),
        static_cast<int>(
            std::lround(bottom - (y - y_lo) / (y_hi - y_lo) * (bottom - top))));
  };

  // Grid and tick labels, then the axes' frame and labels.
  for (double tick : x_ticks) {
    const int x = to_pixel(tick, y_lo).x;
    cv::line(image, {x, top}, {x, bottom}, kGrid, 1, cv::LINE_8);
    const std::string label = FormatNumber(tick);
    DrawText(&image,
             label,
             {x - TextSize(label).width / 2, bottom + text_height + 6});
  }
  for (size_t t = 0; t < y_ticks.size(); ++t) {
    const int y = to_pixel(x_lo, y_ticks[t]).y;
    cv::line(image, {left, y}, {right, y}, kGrid, 1, cv::LINE_8);
    DrawText(&image,
             y_labels[t],
             {left - 6 - TextSize(y_labels[t]).width, y + text_height / 2});
  }
  cv::rectangle(image, {left, top}, {right, bottom}, kBlack, 1, cv::LINE_8);
  DrawText(&image, "loss (log scale)", {left, top - 8});
  const std::string x_label = "seconds";
  DrawText(&image,
           x_label,
           {(left + right - TextSize(x_label).width) / 2, height - 8});
  if (!has_data) {
    const std::string text = "no data";
    const cv::Size size = TextSize(text);
    DrawText(
        &image,
        text,
        {(left + right - size.width) / 2, (top + bottom + size.height) / 2});
  }

  // The curves (exactly their colours: no antialiasing), then the legend.
  for (const Curve& curve : curves) {
    std::vector<cv::Point> pixels;
    for (const auto& [x, y] : curve.points) pixels.push_back(to_pixel(x, y));
    if (pixels.size() == 1) {
      cv::circle(image, pixels[0], 2, curve.color, cv::FILLED, cv::LINE_8);
    } else {
      cv::polylines(image, pixels, false, curve.color, 2, cv::LINE_8);
    }
  }
  for (size_t c = 0; c < curves.size(); ++c) {
    const int y = top + 6 + static_cast<int>(c) * (text_height + 8);
    if (y + text_height > bottom) break;  // No room for more names.
    const int x = right + 12;
    cv::line(image, {x, y}, {x + 20, y}, curves[c].color, 2, cv::LINE_8);
    DrawText(&image, curves[c].name, {x + 26, y + text_height / 2});
  }

  Image<uint8_t> rgb(width, height, 3);
  for (int y = 0; y < height; ++y) {
    const uint8_t* row = image.ptr<uint8_t>(y);
    std::copy(row, row + 3 * width, &rgb.at(0, y));
  }
  return rgb;
}

void WriteLossPlot(const std::string& path,
                   const std::vector<LossSeries>& series,
                   const LossPlotOptions& options) {
  WritePng(path, RenderLossPlot(series, options));
}

}  // namespace pina
