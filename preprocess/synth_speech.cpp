// Speech for the synthetic dataset: espeak-ng in synchronous mode, with its phoneme events as the
// timing ground truth of the animation.
#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cstring>
#include <mutex>

#include "core/error.hpp"
#include "preprocess/synth.hpp"

namespace lipbench::preprocess {
namespace {

std::mutex g_espeak_mutex;
bool g_espeak_ready = false;
int g_sample_rate = 0;

struct Capture {
  std::vector<int16_t> samples;
  std::vector<std::pair<std::string, int>> phonemes;  // mnemonic, audio position (ms)
  int end_ms = -1;
};
Capture* g_capture = nullptr;  // guarded by g_espeak_mutex

extern "C" int synth_callback(short* wav, int n, espeak_EVENT* ev) {
  if (!g_capture) return 0;
  if (wav && n > 0) g_capture->samples.insert(g_capture->samples.end(), wav, wav + n);
  for (; ev && ev->type != espeakEVENT_LIST_TERMINATED; ++ev) {
    if (ev->type == espeakEVENT_PHONEME) {
      char buf[9];
      std::memcpy(buf, ev->id.string, 8);
      buf[8] = '\0';
      g_capture->phonemes.emplace_back(std::string(buf), ev->audio_position);
    } else if (ev->type == espeakEVENT_MSG_TERMINATED || ev->type == espeakEVENT_END) {
      g_capture->end_ms = std::max(g_capture->end_ms, ev->audio_position);
    }
  }
  return 0;
}

void ensure_initialised() {
  if (g_espeak_ready) return;
  int sr = espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr, espeakINITIALIZE_PHONEME_EVENTS);
  if (sr <= 0)
    throw InputError("espeak-ng", "cannot initialise the speech synthesizer (is espeak-ng-data installed?)");
  espeak_SetSynthCallback(synth_callback);
  g_sample_rate = sr;
  g_espeak_ready = true;
}

}  // namespace

std::vector<std::string> voice_fallbacks(const std::string& wanted) {
  std::vector<std::string> out;
  auto add = [&](const std::string& v) {
    if (!v.empty() && std::find(out.begin(), out.end(), v) == out.end()) out.push_back(v);
  };
  add(wanted);
  const size_t plus = wanted.find('+');
  const std::string lang = wanted.substr(0, plus);
  if (plus != std::string::npos) add(lang);
  add("en");
  return out;
}

Utterance synthesize_speech(const std::string& text, const VoiceSettings& voice) {
  std::lock_guard<std::mutex> lock(g_espeak_mutex);
  ensure_initialised();
  Utterance u;
  u.sample_rate = g_sample_rate;
  for (const auto& name : voice_fallbacks(voice.voice)) {
    if (espeak_SetVoiceByName(name.c_str()) == EE_OK) {
      u.voice = name;
      break;
    }
  }
  if (u.voice.empty()) throw InputError("espeak-ng", "no voice of '" + voice.voice + "' (nor 'en') is installed");
  // Every parameter is set for every utterance: espeak-ng keeps them between calls.
  espeak_SetParameter(espeakRATE, std::clamp(voice.rate, espeakRATE_MINIMUM, espeakRATE_MAXIMUM), 0);
  espeak_SetParameter(espeakPITCH, std::clamp(voice.pitch, 0, 100), 0);
  espeak_SetParameter(espeakRANGE, std::clamp(voice.range, 0, 100), 0);
  espeak_SetParameter(espeakVOLUME, 100, 0);
  espeak_SetParameter(espeakPUNCTUATION, espeakPUNCT_NONE, 0);

  Capture cap;
  g_capture = &cap;
  espeak_ERROR err = espeak_Synth(text.c_str(), text.size() + 1, 0, POS_CHARACTER, 0, espeakCHARS_UTF8, nullptr, nullptr);
  if (err == EE_OK) err = espeak_Synchronize();
  g_capture = nullptr;
  if (err != EE_OK) throw InputError("espeak-ng", "speech synthesis failed for \"" + text + "\"");
  if (cap.samples.empty()) throw InputError("espeak-ng", "no audio for \"" + text + "\"");

  u.samples = std::move(cap.samples);
  const double total = static_cast<double>(u.samples.size()) / u.sample_rate;
  for (size_t i = 0; i < cap.phonemes.size(); ++i) {
    PhonemeEvent e;
    e.phoneme = cap.phonemes[i].first;
    e.start = std::min(total, cap.phonemes[i].second / 1000.0);
    e.end = i + 1 < cap.phonemes.size() ? cap.phonemes[i + 1].second / 1000.0 : total;
    e.end = std::clamp(e.end, e.start, total);
    u.phonemes.push_back(std::move(e));
  }
  return u;
}

}  // namespace lipbench::preprocess
