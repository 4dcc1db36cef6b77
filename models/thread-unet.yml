%YAML:1.0
---
format: suturebox-detector
version: 1
onnx: "thread-unet.onnx"
tile: 64
batch: 16
margin: 4
input_name: image
output_name: prob
input_scale: 3.9215686274509803e-03
channel_order: RGB
channels: "4,8,16,32"
levels: 3
max_abs_diff_opencv: 5.4240226745605469e-06
opencv_forward_ms: 1.7655661999015138e+01
opencv_forward_threads: 2
train_checkpoint_step: 14000
train_label_source: label
train_seed: 1
train_steps: 16000
train_wall_seconds: 1.8566852653026581e+03
val_iou_vs_label: 7.2144952939831575e-01
val_precision_vs_label: 8.5391484755547542e-01
val_recall_vs_label: 8.2303077725612939e-01
val_iou_vs_gt: 7.8164668893692280e-01
val_precision_vs_gt: 8.9703229298213960e-01
val_recall_vs_gt: 8.5869095932993700e-01
